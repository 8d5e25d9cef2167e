"""``warpwater view``: a simulated stage (or a live simulation) in the browser, through viser
(a Python-served three.js viewer, ``pip install "warpwater[view]"``).

Data flow: :mod:`.stage_stream` reads one frame of a stage at a time, :mod:`.water_mesh`
turns a water surface into world-space vertices and foam colours (Warp kernels),
:mod:`.glb` packs them for the browser, :mod:`.server` shows them with playback controls,
:mod:`.live` runs the simulation as it is watched, :mod:`.cli` is the command. viser is
imported only inside :mod:`.server`.
"""
