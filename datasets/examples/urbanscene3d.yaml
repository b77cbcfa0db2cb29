# UrbanScene3D scenes (Lin et al., ECCV 2022; https://vcc.tech/UrbanScene3D). The project cannot
# ship them: download the scenes you want under that dataset's own licence and point `mesh` at
# the files (paths are relative to this file, or absolute, or ~/...). See datasets/README.md.
#   viewtour validate datasets/examples/urbanscene3d.yaml
#   viewtour run datasets/examples/urbanscene3d.yaml --datasets polytech -j 1
# The meshes are large OBJ (real scenes, reconstructed) or FBX (synthetic scenes) in CENTIMETRES
# with Y up, so every dataset sets scale 0.01 (cm -> m) and up_axis y. They carry no CRS: the
# map formats of export need geo_origin (the WGS84 position of the file's own 0,0,0); without
# one, keep `formats: csv,ply,report`.
workdir: ~/viewtour-work/urbanscene3d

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
  - name: polytech
    mesh: ~/data/UrbanScene3D/real/PolyTech/PolyTech_fine.obj
    surface: {scale: 0.01, up_axis: y}
    export:
      formats: csv,ply,report
  - name: artsci
    mesh: ~/data/UrbanScene3D/real/ArtSci/ArtSci_fine.obj
    surface: {scale: 0.01, up_axis: y}
    export:
      formats: csv,ply,report
  - name: school
    # a synthetic scene (FBX; assimp applies the file's own unit scale first, check the
    # surface log's bounding box and drop `scale` if the file already says centimetres)
    mesh: ~/data/UrbanScene3D/synthetic/School/School.fbx
    surface: {scale: 0.01, up_axis: y}
    export:
      geo_origin: {lat: 22.5350, lon: 113.9300, alt: 0.0}   # where you fly: your own figure

# Campus-scale scenes (about 1 km^2): the city-tile options of denhaag_tile.yaml.
surface:
  sample_spacing: 3.0
  ground: exclude
viewpoints:
  target_gsd_cm: 1.5
  viewpoint_spacing: 25.0
  max_viewpoints: 2000
optimize:
  seed: 1
  time_limit: 120

executor:
  type: local
  jobs: 1               # these meshes are large: one dataset at a time on a workstation
  slurm:                # viewtour run ... --executor slurm --wait
    partition: cpu
    time: "04:00:00"
    cpus: 8
    mem: 32G
    visibility_chunks: 8
    stages:
      optimize: {cpus: 4, time: "01:00:00"}
