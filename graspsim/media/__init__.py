"""Pictures of trials: per-trial snapshots and contact sheets (:mod:`graspsim.media.snapshots`),
videos (:mod:`graspsim.media.video`) and the live viewer (:mod:`graspsim.media.viewer`)."""
