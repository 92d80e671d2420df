# yaml-language-server: $schema=../../schemas/dossier.schema.json
# The external artifacts: measured outside dossier (here: transcribed from the paper by
# tools/transcribe.py), recorded in dossier.ledger after the preregistration's freeze.
preregistrations:
  transcription:
    title: The paper's printed numbers, recomputed from transcribed raw inputs
    text: prereg/transcription.md
    files: [tools/transcribe.py]

artifacts:
  # Hardware trials (Table tab:trials): trial,success,mode; paired by trial (initial position).
  trials-act-ceiling: {path: data/trials/act-ceiling.csv, status: confirmatory, prereg: transcription}
  trials-act-redirect: {path: data/trials/act-redirect.csv, status: confirmatory, prereg: transcription}
  trials-act-ft: {path: data/trials/act-ft.csv, status: confirmatory, prereg: transcription}
  trials-act-ascent: {path: data/trials/act-ascent.csv, status: confirmatory, prereg: transcription}
  trials-act-theta0: {path: data/trials/act-theta0.csv, status: confirmatory, prereg: transcription}
  trials-pi05-ceiling: {path: data/trials/pi05-ceiling.csv, status: confirmatory, prereg: transcription}
  trials-pi05-redirect: {path: data/trials/pi05-redirect.csv, status: confirmatory, prereg: transcription}
  trials-pi05-ft: {path: data/trials/pi05-ft.csv, status: confirmatory, prereg: transcription}
  trials-pi05-ascent: {path: data/trials/pi05-ascent.csv, status: confirmatory, prereg: transcription}
  trials-pi05-theta0: {path: data/trials/pi05-theta0.csv, status: confirmatory, prereg: transcription}
  # PushT rollouts, 250 per seed (Tables tab:pushtgate, tab:pushtseeds): rollout,success.
  pusht-ceiling-1: {path: data/pusht/ceiling-1.csv, status: confirmatory, prereg: transcription}
  pusht-ceiling-2: {path: data/pusht/ceiling-2.csv, status: confirmatory, prereg: transcription}
  pusht-ceiling-3: {path: data/pusht/ceiling-3.csv, status: confirmatory, prereg: transcription}
  pusht-ceiling-4: {path: data/pusht/ceiling-4.csv, status: confirmatory, prereg: transcription}
  pusht-ceiling-5: {path: data/pusht/ceiling-5.csv, status: confirmatory, prereg: transcription}
  pusht-theta0-s1000: {path: data/pusht/theta0-s1000.csv, status: confirmatory, prereg: transcription}
  pusht-theta0-s2000: {path: data/pusht/theta0-s2000.csv, status: confirmatory, prereg: transcription}
  pusht-theta0-s3000: {path: data/pusht/theta0-s3000.csv, status: confirmatory, prereg: transcription}
  pusht-s1000-ascent020: {path: data/pusht/s1000-ascent020.csv, status: confirmatory, prereg: transcription}
  # Over budget and guard-stopped (150/200 steps): exploratory in the paper, so here too.
  pusht-s1000-ascent050: {path: data/pusht/s1000-ascent050.csv, status: exploratory}
  pusht-s1000-ft200: {path: data/pusht/s1000-ft200.csv, status: confirmatory, prereg: transcription}
  # ACT action banks [obs, samples, horizon, dim] = [4, 1, 50, 3] (Table tab:floors).
  bank-retrain-1: {path: data/banks/retrain-1.npy, status: confirmatory, prereg: transcription}
  bank-retrain-2: {path: data/banks/retrain-2.npy, status: confirmatory, prereg: transcription}
  bank-retrain-3: {path: data/banks/retrain-3.npy, status: confirmatory, prereg: transcription}
  bank-theta0: {path: data/banks/theta0.npy, status: confirmatory, prereg: transcription}
  bank-r200: {path: data/banks/r200.npy, status: confirmatory, prereg: transcription}
  bank-r400: {path: data/banks/r400.npy, status: confirmatory, prereg: transcription}
  bank-b50: {path: data/banks/b50.npy, status: confirmatory, prereg: transcription}
  bank-b100: {path: data/banks/b100.npy, status: confirmatory, prereg: transcription}
  bank-b200: {path: data/banks/b200.npy, status: confirmatory, prereg: transcription}
  bank-b300: {path: data/banks/b300.npy, status: confirmatory, prereg: transcription}
  bank-b400: {path: data/banks/b400.npy, status: confirmatory, prereg: transcription}
  bank-ft200: {path: data/banks/ft200.npy, status: confirmatory, prereg: transcription}
  # The region label of each bank observation.
  bank-regions: {path: data/banks/regions.json, status: confirmatory, prereg: transcription}
