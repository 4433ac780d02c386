# The reactive planner's decision at one tick (paper III-C), on /planner/intent: the motion intent
# s = [s_a, s_p], the object it concerns and the planned states. Everything needed to understand a
# decision afterwards from the bag.
std_msgs/Header header             # stamp: the joint state the tick ran on; frame_id: world

uint8 APPROACH = 0                 # s_p: approach the target (free space, pushing an operable object,
                                   # going round an inoperable one)
uint8 PERCEIVE = 1                 # s_a: probe the object in contact until its model is confident

uint8 intent
int32 object_id                    # the object it concerns, of /understanding/objects: the probed one when
                                   # perceiving, else the one in contact (-1: none)
string object_class                # its class then: unknown | fixed | movable | elastic ('' : none)
float64 confidence                 # its perception confidence sigma (NaN: none)
float64 contact_force              # N, the skin's contact force on it (0: no contact)
float64[2] planned_state           # m, x* in the table plane: g* when approaching, k* when perceiving
float64[2] local_target            # m, g*: the target mapped into the local energy domain (eqs. 29-30)
float64[2] force                   # N, F* of this tick (also on /planner/force)
builtin_interfaces/Time contact_stamp  # when the skin contact this tick's F* was computed from was sensed (its
                                   # /skin/contacts stamp, robot time); zero: no contact
