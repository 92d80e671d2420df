/* Conveniences only: the page is complete without them. */
(function () {
  var input = document.getElementById("stage-filter");
  if (!input) return;
  input.parentNode.parentNode.hidden = false;
  var rows = document.querySelectorAll("table.stages tbody tr");
  var count = document.getElementById("stage-count");
  function apply() {
    var q = input.value.toLowerCase(), shown = 0;
    rows.forEach(function (r) {
      var hit = !q || r.textContent.toLowerCase().indexOf(q) >= 0;
      r.style.display = hit ? "" : "none";
      if (hit) shown++;
    });
    count.textContent = shown + " of " + rows.length;
  }
  input.addEventListener("input", apply);
  apply();
})();
