"""The MJCF files of the scene, the robot and the objects, shipped as the package data of
``graspsim.models``: ``pyproject.toml`` maps that package to this folder, so this folder stays
the one source and a wheel carries the files as ``graspsim/models/``. Found through
:data:`graspsim.model_files.MODELS_DIR`; laid out as MuJoCo Menagerie does (``wam_bhand/`` with
the robot and its ``scene.xml``, ``world.xml``, ``table/``, ``objects/<name>/``)."""
