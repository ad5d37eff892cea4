"""Sim-to-real gap analysis (DESIGN §7, issue #7): where the gap lies, which effect causes it, how far it shrinks.

Pure cores over arrays: `data` (logs -> filtered accelerations), `effects` (the effect
library), `fit` (joint least squares + searched parameters), `selection` (forward selection
with held-out tests), `localize`, `predict`; `diagnose` ties them together. File I/O lives in
`gcs.commands.gap` and `report` (HTML).
"""
