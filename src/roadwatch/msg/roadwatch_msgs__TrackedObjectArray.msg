# roadwatch_msgs/msg/TrackedObjectArray: all objects of one frame.
std_msgs/Header header           # stamp: time of the frame (data clock); frame_id: the map frame
TrackedObject[] objects
