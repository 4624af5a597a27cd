walls:
- name: south-west
  rect_m: [0, 0, 18, 0.3]
  height_m: 6.0
- name: south-east
  rect_m: [22, 0, 40.0, 0.3]
  height_m: 6.0
- name: north
  rect_m: [0, 24.7, 40.0, 25.0]
  height_m: 6.0
- name: west-low
  rect_m: [0, 0.3, 0.3, 5]
  height_m: 6.0
- name: west-high
  rect_m: [0, 6, 0.3, 24.7]
  height_m: 6.0
- name: east-low
  rect_m: [39.7, 0.3, 40.0, 20]
  height_m: 6.0
- name: east-high
  rect_m: [39.7, 21, 40.0, 24.7]
  height_m: 6.0
- name: office-south-a
  rect_m: [0.3, 18, 5, 18.12]
  height_m: 3.0
- name: office-south-b
  rect_m: [6, 18, 12.12, 18.12]
  height_m: 3.0
- name: office-east-a
  rect_m: [12, 18.12, 12.12, 20]
  height_m: 3.0
- name: office-east-b
  rect_m: [12, 21, 12.12, 24.7]
  height_m: 3.0
- name: office-partition
  rect_m: [6, 18.12, 6.12, 24.7]
  height_m: 3.0
- name: store-west-a
  rect_m: [30, 0.3, 30.12, 3]
  height_m: 3.0
- name: store-west-b
  rect_m: [30, 4.5, 30.12, 8]
  height_m: 3.0
- name: store-north
  rect_m: [30, 8, 39.7, 8.12]
  height_m: 3.0
- name: pillar-1
  rect_m: [9.75, 5.75, 10.25, 6.25]
  height_m: 6.0
- name: pillar-2
  rect_m: [19.75, 5.75, 20.25, 6.25]
  height_m: 6.0
- name: pillar-3
  rect_m: [9.75, 12.75, 10.25, 13.25]
  height_m: 6.0
- name: pillar-4
  rect_m: [19.75, 12.75, 20.25, 13.25]
  height_m: 6.0
- name: pillar-5
  rect_m: [29.75, 12.75, 30.25, 13.25]
  height_m: 6.0
floor: true
ceiling_m: null
boxes:
- name: CNC-1
  rect_m: [14.0, 8.5, 18.0, 10.5]
  height_m: 2.2
- name: CNC-2
  rect_m: [23.0, 8.5, 27.0, 10.5]
  height_m: 2.2
- name: PRESS
  rect_m: [24.0, 15.0, 28.0, 18.0]
  height_m: 3.5
shelving:
- name: SHELF-1
  rect_m: [33.0, 10.0, 38.5, 11.0]
  height_m: 2.5
  levels: 4
stairways:
- name: stairway
  rect_m: [14.0, 21.5, 20.0, 24.5]
  steps: 12
  rise_m: 3.0
  direction: +x
meshes: []
test_points:
  A: [5.0, 3.0, 0.0]
  B: [18.5, 3.0, 90.0]
  C: [21.0, 11.5, 0.0]
  D: [34.0, 4.0, 180.0]
  E: [22.0, 19.5, -90.0]
  F: [6.0, 14.5, 45.0]
