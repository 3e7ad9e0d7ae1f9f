"""actor-drake: ACTOR (active tactile-based category-level reconstruction and pose
estimation of transparent objects) as a Drake systems diagram.

Sub-packages, one concern each:

- ``objects``        category-level synthetic objects, the paper's nine test objects, user meshes
- ``pointcloud``     surface sampling, unit-cube normalisation, voxel subsampling, PLY I/O
- ``metrics``        Chamfer, Hausdorff, EMD, ADI
- ``world``          scenario configs and the Drake plant (UR5, Robotiq 2F-140, pads, table, object)
- ``tactile``        the taxel layout and the TactileSensor system
- ``actions``        touch / pinch actions and the ActionExecutor system
- ``planning``       occupancy grid, next-best-touch planner and baselines
- ``reconstruction`` the PointNet + self-attention autoencoder, training, GPIS baseline
- ``estimation``     TIQF pose and scale estimation, ICP and Sparse ICP baselines
- ``pipeline``       the full ACTOR diagram, the explore job and the evaluation
"""

__version__ = "0.4.1"
