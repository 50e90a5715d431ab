band_m:
- 0.135
- 0.54
free_thresh: 0.196
image: navmap.png
negate: 0
occupied_thresh: 0.65
origin:
- -19.85
- -20.0
- 0.0
resolution: 0.05
values:
  free: 0
  occupied: 100
  unknown: -1
