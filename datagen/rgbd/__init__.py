"""The RGB-D (mixed-reality) mode: real colour + depth frames, their support plane and lighting,
and scenes placed on them."""
