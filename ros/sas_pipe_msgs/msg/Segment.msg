# The demonstrator's current skill segment: its index in the segment order
# (approach, grasp, turn, reposition, push, traverse) and its name; and the controller phase
# it runs within the segment: `phase` named within its segment ("grasp.insert"), `phase_index`
# its position in the demonstrator's list of every phase in task order.
std_msgs/Header header
int32 index
string name
string phase
int32 phase_index
