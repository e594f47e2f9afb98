# fusion_msgs/msg/FusedObjectList: the fused objects of one frame.
std_msgs/Header header
FusedObject[] object_list
