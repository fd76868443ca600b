"""Tools over any NOCS-layout folder: `datagen verify` (labels against pixels) and `datagen
preview` (a contact sheet)."""
