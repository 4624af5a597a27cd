description: 'plan2pcd sample factory: wall geometry in metres, map frame x right, y up'
drawing: factory.png
metres_per_pixel: 0.02
origin_px: [200, 1450]
size_px: [2400, 1800]
building_m: [40.0, 25.0]
wall_height_m: {outer: 6.0, inner: 3.0, pillar: 6.0}
walls:
- name: south-west
  kind: outer
  rect_m: [0, 0, 18, 0.3]
- name: south-east
  kind: outer
  rect_m: [22, 0, 40.0, 0.3]
- name: north
  kind: outer
  rect_m: [0, 24.7, 40.0, 25.0]
- name: west-low
  kind: outer
  rect_m: [0, 0.3, 0.3, 5]
- name: west-high
  kind: outer
  rect_m: [0, 6, 0.3, 24.7]
- name: east-low
  kind: outer
  rect_m: [39.7, 0.3, 40.0, 20]
- name: east-high
  kind: outer
  rect_m: [39.7, 21, 40.0, 24.7]
- name: office-south-a
  kind: inner
  rect_m: [0.3, 18, 5, 18.12]
- name: office-south-b
  kind: inner
  rect_m: [6, 18, 12.12, 18.12]
- name: office-east-a
  kind: inner
  rect_m: [12, 18.12, 12.12, 20]
- name: office-east-b
  kind: inner
  rect_m: [12, 21, 12.12, 24.7]
- name: office-partition
  kind: inner
  rect_m: [6, 18.12, 6.12, 24.7]
- name: store-west-a
  kind: inner
  rect_m: [30, 0.3, 30.12, 3]
- name: store-west-b
  kind: inner
  rect_m: [30, 4.5, 30.12, 8]
- name: store-north
  kind: inner
  rect_m: [30, 8, 39.7, 8.12]
- name: pillar-1
  kind: pillar
  rect_m: [9.75, 5.75, 10.25, 6.25]
- name: pillar-2
  kind: pillar
  rect_m: [19.75, 5.75, 20.25, 6.25]
- name: pillar-3
  kind: pillar
  rect_m: [9.75, 12.75, 10.25, 13.25]
- name: pillar-4
  kind: pillar
  rect_m: [19.75, 12.75, 20.25, 13.25]
- name: pillar-5
  kind: pillar
  rect_m: [29.75, 12.75, 30.25, 13.25]
doors:
- name: gate
  from_m: [18.0, 0.15]
  to_m: [22.0, 0.15]
- name: west-door
  from_m: [0.15, 5.0]
  to_m: [0.15, 6.0]
- name: east-door
  from_m: [39.85, 20.0]
  to_m: [39.85, 21.0]
- name: office-door
  from_m: [5.0, 18.06]
  to_m: [6.0, 18.06]
- name: office-east-door
  from_m: [12.06, 20.0]
  to_m: [12.06, 21.0]
- name: store-door
  from_m: [30.06, 3.0]
  to_m: [30.06, 4.5]
machines:
- name: CNC-1
  rect_m: [14.0, 8.5, 18.0, 10.5]
  height_m: 2.2
- name: CNC-2
  rect_m: [23.0, 8.5, 27.0, 10.5]
  height_m: 2.2
- name: PRESS
  rect_m: [24.0, 15.0, 28.0, 18.0]
  height_m: 3.5
- name: SHELF-1
  rect_m: [33.0, 10.0, 38.5, 11.0]
  height_m: 2.5
stairway:
  name: stairway
  rect_m: [14.0, 21.5, 20.0, 24.5]
  steps: 12
  rise_m: 3.0
  direction: +x
title_block_px: [1640, 1560, 2360, 1780]
scale_bar:
  p1_px: [1700, 1740]
  p2_px: [2200, 1740]
  length_m: 10.0
