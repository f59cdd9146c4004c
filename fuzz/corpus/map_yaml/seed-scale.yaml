image: m.png
mode: scale
resolution: 0.1
origin: [-1.0e3, 2, 0.5]
negate: 1
occupied_thresh: 0.9
free_thresh: 0.1
