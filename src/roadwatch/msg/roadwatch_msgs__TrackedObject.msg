# roadwatch_msgs/msg/TrackedObject: one tracked road user in the metric map frame.
# NaN in a float field means "not given" (roadwatch then estimates it or uses class defaults).
string id                        # stable track id of the physical object
string classification           # class name: CAR TRUCK TRAILER VAN MOTORCYCLE BUS PEDESTRIAN BICYCLE EMERGENCY_VEHICLE OTHER
geometry_msgs/Point position     # m, box centre (z may be NaN)
geometry_msgs/Vector3 velocity   # m/s in the map frame (z unused)
float64 yaw                      # rad, counter-clockwise from +x
geometry_msgs/Vector3 size       # m: x = length, y = width, z = height
float64 score                    # detection / track confidence 0..1
