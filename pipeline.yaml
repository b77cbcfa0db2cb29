# The bundled demo (datasets/demo: a few buildings with pitched roofs on a ground plate).
#   viewtour run            # or tools/demo, which also builds what is missing
# Outputs: work/runs/demo/<stage>/ (links into the content-addressed cache work/cache/).
# Reference of every key: docs/runner.md. Options of a stage: viewtour-<stage> --help.
workdir: work

# Shared camera: passed to every stage that declares these options (1-inch 20 MP survey camera).
camera:
  sensor_width_mm: 13.2
  sensor_height_mm: 8.8
  focal_mm: 8.8
  image_width: 5472
  image_height: 3648

# Shared drone (SPEC 2.7): passed to every stage that declares the key (viewpoints takes the
# gimbal range; optimize and export the battery, hover and mission figures). Profiles and their
# published figures: docs/sorties.md.
drone:
  profile: mavic3e   # DJI Mavic 3 Enterprise class, 77 Wh, gimbal -90..+35 deg

datasets:
  - name: demo
    mesh: datasets/demo/demo_scene.obj

surface:
  sample_spacing: 1.0

viewpoints:
  target_gsd_cm: 0.5
  viewpoint_spacing: 6.0

visibility:
  min_views: 3

graph:
  clearance: 3.0

optimize:
  solver: ga
  seed: 1
  time_limit: 10       # s (the GA stops after the generation that passes it)

export:
  formats: all
  # The demo mesh is local (no CRS): place its (0,0,0) somewhere (Delft) for the map formats.
  geo_origin: {lat: 52.0116, lon: 4.3571, alt: 0.0}

executor:
  type: local          # local | slurm (or --executor slurm)
  jobs: 1              # datasets run in parallel (local)
  slurm:
    time: "00:30:00"
    cpus: 2
    mem: 4G
    visibility_chunks: 2
