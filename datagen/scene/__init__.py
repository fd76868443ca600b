"""A scene before any GL: its plain-data description, the sampling of the synthetic-table mode
(objects on the table, distractors, materials, lights, cameras) and its background images."""
