version: 1
drawing: factory.png
preprocess:
  ink: all
  min_thickness_px: 4
  min_area_px: 200
  ignore:
  - [1640, 1560, 2360, 1780]
scale:
  pairs:
  - p1_px: [1700, 1740]
    p2_px: [2200, 1740]
    length_m: 10.0
  - p1_px: [200.0, 1510]
    p2_px: [2200.0, 1510]
    length_m: 40.0
  origin_px: [200, 1450]
sampling: {walls: fill, gap_m: 0.2}
extrusion: {z_min_m: 0.0, height_m: 3.0}
