# fusion_msgs/msg/FusedObject: one object of the first implementation's fused perception
# (roadside cameras + LiDAR). The layout follows that implementation; the names are roadwatch's.
uint32 object_ID                 # track id
uint8 object_class               # class id, TUMTraf order: 0 CAR 1 TRUCK 2 TRAILER 3 VAN 4 MOTORCYCLE 5 BUS 6 PEDESTRIAN 7 BICYCLE 8 EMERGENCY_VEHICLE 9 OTHER
float64[3] position              # m, x y z in the road frame
float64[3] speed                 # m/s, velocity vector (x y z)
float64[3] dimensions            # m: length, width, height
