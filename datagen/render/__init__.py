"""From a scene to a view's pixels and labels: pyrender passes (renderer, framebuffer, baked
shading), compositing over a background, contact shadows and the NOCS labels of the passes."""
