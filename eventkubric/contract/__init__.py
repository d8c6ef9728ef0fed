"""The sample-file contract, the floor every stage and tool stands on: `schema` (every key, dtype, shape
and unit), `conventions` (event record, frame times, sRGB), `h5io` (compression, chunking), `sample_file`
(the one `open_sample`), `event_window` (events by time via ms_to_idx) and `etap_time` (the ETAP export's
time base, shared by the export and the loader).

Imports nothing of eventkubric but `errors`, and no Blender, PyBullet, trimesh or torch.
"""
