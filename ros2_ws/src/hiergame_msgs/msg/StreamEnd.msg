# End of a node's output stream: sent once, after its last message on `topic`.
# Consumers finish when they have processed `count` messages of that topic (messages on
# different topics are not ordered with respect to each other, so the count, not the arrival
# of this message, says when everything has been seen).

# stamp: sim time of the last message sent; frame_id: "map".
std_msgs/Header header
# Name of the node that ends its stream ("replay_node", "game_builder", "solver").
string node
# The topic whose stream ended, and how many messages were published on it.
string topic
uint64 count
