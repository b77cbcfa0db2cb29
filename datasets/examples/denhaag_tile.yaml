# The Den Haag tile (844 LoD2 buildings + TIN terrain, 787 x 672 m, 41k triangles, EPSG:7415)
# in datasets/denhaag_tile01_lod2_terrain (Den Haag open data via dtcc-core, MIT; see its
# SOURCE.txt), with the project's default city-tile options. Used by tools/bench-pipeline.
#   viewtour run datasets/examples/denhaag_tile.yaml
# Paths are relative to this file.
workdir: ../../work/denhaag

camera:            # 1-inch 20 MP survey camera (SPEC 2.2 default)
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
  - name: denhaag_tile01
    # CityJSON keeps the CRS (EPSG:7415), so exports are geo-referenced without geo_origin.
    mesh: ../denhaag_tile01_lod2_terrain/DenHaag_01.city.json

# City-tile options: coarser than the single-building defaults so that a 0.5 km^2 tile plans in
# a few minutes on 2 cores (tools/bench-pipeline prints the figures).
surface:
  sample_spacing: 2.5     # m between surface samples
  ground: exclude         # terrain is not a photogrammetry target
viewpoints:
  target_gsd_cm: 1.5      # standoff about 55 m with this camera
  viewpoint_spacing: 20.0 # m between candidates
  max_viewpoints: 2000
  # Extra takeoff/landing points for sorties (SPEC 2.7), three open spots in the tile's streets
  # (checked: each 10 m above the terrain, clear of the buildings; docs/viewpoints-visibility.md):
  # homes: [{lat: 52.103285, lon: 4.271605}, {lat: 52.103882, lon: 4.273927},
  #         {lat: 52.105941, lon: 4.269788}]
visibility: {}
graph: {}
optimize:
  solver: ga
  seed: 1
  time_limit: 60          # s; the GA stops after the generation that passes it
export:
  formats: all

executor:
  type: local
  slurm:
    time: "01:00:00"
    cpus: 4
    mem: 8G
    visibility_chunks: 4
    stages:
      optimize: {cpus: 2, time: "00:30:00"}
