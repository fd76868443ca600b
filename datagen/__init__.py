"""CAMERA-style mixed-reality data generation: meshes, scenes, pyrender passes, NOCS-layout writer.

The only package that imports pyrender (in datagen.renderer, loaded lazily by the workers).
"""
