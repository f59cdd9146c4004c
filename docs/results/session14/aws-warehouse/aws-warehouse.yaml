# map_server parameters of map 005 of aws-robotics/aws-robomaker-small-warehouse-world
# (its maps/005/map.yaml, which names the image map_rotated.png). Put that image beside this file.
image: map_rotated.png
resolution: 0.05
origin: [-7.0, -10.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
