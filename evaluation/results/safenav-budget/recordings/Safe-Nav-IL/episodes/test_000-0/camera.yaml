baseline: 0.08
cx: 319.5
cy: 239.5
depth_scale: 5000.0
fx: 589.3666835307065
fy: 589.3666835307065
height: 480
width: 640
