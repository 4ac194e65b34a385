"""Build-time tools: the C shim in front of pythonfmu (:mod:`buildtools.shim`), FMI cross-check
artefacts (:mod:`buildtools.crosscheck`) and the SSP package of the closed loop
(:mod:`buildtools.ssp`). Used by ``build_fmus.py``; nothing here is shipped inside an FMU."""
