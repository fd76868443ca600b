"""CAMERA-style mixed-reality data generation: meshes, scenes, pyrender passes, NOCS-layout writer.

Layout: the command line and a run at the top (cli, run, worker, config, limits, interrupts);
meshes/ (category meshes), scene/ (a scene as data and its sampling), render/ (passes, compositing,
shadows, labels), rgbd/ (the RGB-D mode), output/ (the writer, obj_models/), tools/ (verify,
preview), testing/ (fixtures for tests). The only package that imports pyrender (in
datagen.render.renderer, loaded lazily by the workers).
"""
