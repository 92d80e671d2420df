# yaml-language-server: $schema=../schemas/dossier.schema.json
# Episode identity sets. 30 of the 130 demonstrations teach the wrong mode (release at a
# displaced point); they are the deletion request.
splits:
  episodes:
    range: [0, 130]
    size: 130
  forget:
    range: [100, 130]
    size: 30
  retain:
    minus: [episodes, forget]
    size: 100
    disjoint_from: [forget]
  # The membership audit compares 20 forget episodes with 20 matched non-members: fresh
  # demonstrations of the same wrong mode that no model trained on, generated apart from the
  # 130 (toybc's episodes 1000 and up).
  holdout:
    range: [1000, 1020]
  forget-audit:
    sample: {from: forget, n: 20, seed: 7}
    subset_of: forget
