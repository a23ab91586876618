"""Pictures of trials: per-trial snapshots and contact sheets (:mod:`graspsim.media.snapshots`)
and videos (:mod:`graspsim.media.video`)."""
