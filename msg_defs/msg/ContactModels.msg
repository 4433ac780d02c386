# Least-squares contact models θ = [K, D, C] of the objects touched so far (environment understanding
# node; paper eqs. 5-15): F = K Δx + D ẋ + C along the push direction. Per-object flat arrays.
std_msgs/Header header   # stamp: the newest contact pair; frame_id: world

uint32[] object_ids      # ids of imp_msgs/ObjectList
float64[] stiffness      # K [N/m]
float64[] damping        # D [N·s/m]
float64[] constant_force # C [N]
float64[] covariance     # 9 per object: cov(θ), row-major in [K, D, C]
float64[] criterion      # J1 [N²], residual sum of squares
float64[] confidence     # σ in [0, 1]; classified only above the node's threshold
string[] classes         # unknown | fixed | movable | elastic
uint32[] pairs           # contact pairs ψ used
