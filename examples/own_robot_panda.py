"""Your own robot, end to end: a Franka Panda from pybullet_data reaching past a box.

The walk-through of docs/usage.md ("Your own robot"), runnable as it stands
(``python examples/own_robot_panda.py``; tests/test_own_robot_example.py runs it):

1. collision checking in your own pybullet client (``RobotCollisionChecker``), with the
   Panda's fingers, which touch at every configuration, passed as ``allowed_pairs``;
2. lever arms from the URDF (``KinematicChain``);
3. the penetration certificate, which turns a collision into a box of configurations that
   all collide;
4. the ``ShrinkingSampler``, which is told every certified box and draws from what is left.
"""

from __future__ import annotations

import numpy as np
import pybullet
import pybullet_data

# OMPL through shrink_sampler's door (importing ompl yourself afterwards is fine).
from shrink_sampler import ShrinkingSampler
from shrink_sampler.carving.penetration_certificate import PenetrationCertificate
from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker
from shrink_sampler.ompl_adapter import ob, og
from shrink_sampler.ompl_adapter.drop_in_sampler import boxes_within_bounds, voxel_aligned_box
from shrink_sampler.ompl_adapter.robot_validity_checker import RobotValidityChecker
from shrink_sampler.ompl_adapter.seeding import seed_ompl
from shrink_sampler.robot.kinematic_chain import KinematicChain

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
URDF = f"{pybullet_data.getDataPath()}/franka_panda/panda.urdf"
TRACKED = (0, 1, 2, 3, 4, 5)  # a tree tracks at most 6 joints
# Cells of 1/128 of each joint's range: a certified box is often only about two of them wide on
# the joints with the longest lever arms, and carving keeps only the cells it holds whole.
DEPTH = 7


def main(iterations: int = 1500, seed: int = 1) -> dict:
    client = pybullet.connect(pybullet.DIRECT)
    try:
        robot = pybullet.loadURDF(URDF, useFixedBase=True, physicsClientId=client)
        box = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=(0.1, 0.1, 0.3), physicsClientId=client)
        pybullet.createMultiBody(0, box, basePosition=(0.45, 0.0, 0.3), physicsClientId=client)

        # 1. The checker: every other body is an obstacle; the fingers may touch each other.
        checker = RobotCollisionChecker(client, robot, JOINTS, RobotCheckerOptions(
            allowed_pairs=(("panda_leftfinger", "panda_rightfinger"),)))
        # 2. Lever arms, read from the same URDF.
        chain = KinematicChain.from_urdf(URDF, JOINTS)

        space = ob.RealVectorStateSpace(7)
        bounds = ob.RealVectorBounds(7)
        for k in range(7):
            bounds.setLow(k, float(chain.lower[k]))
            bounds.setHigh(k, float(chain.upper[k]))
        space.setBounds(bounds)
        space.setup()
        setup = og.SimpleSetup(space)
        setup.setStateValidityChecker(RobotValidityChecker(setup.getSpaceInformation(), checker))

        # 3 and 4. Every collision's certified box, carved as whole voxels of the sampler's tree.
        seed_ompl(seed)  # OMPL's own RNG too: the same seed plans the same way
        sampler = ShrinkingSampler(space, tracked=TRACKED, depth=DEPTH, rng=np.random.default_rng(seed))
        space.setStateSamplerAllocator(sampler.allocator())
        certificate = PenetrationCertificate(chain, list(TRACKED))
        low, high = chain.lower[list(TRACKED)], chain.upper[list(TRACKED)]
        carved = []

        def on_collision(reports) -> None:
            for box_low, box_high in certificate.boxes(reports):
                for part in boxes_within_bounds(box_low[list(TRACKED)], box_high[list(TRACKED)], low, high):
                    block = voxel_aligned_box(*part, low, high, DEPTH)
                    if block is not None:
                        carved.append(sampler.carve_region(block))

        checker.add_collision_listener(on_collision)

        # Reach from the left of the box to its right, around it.
        start, goal = ob.State(space), ob.State(space)
        for k, (a, b) in enumerate(zip([-1.2, 0.5, 0.0, -1.8, 0.0, 2.0, 0.8], [1.2, 0.5, 0.0, -1.8, 0.0, 2.0, 0.8])):
            start[k], goal[k] = a, b
        setup.setStartAndGoalStates(start, goal)
        planner = og.RRTstar(setup.getSpaceInformation())
        setup.setPlanner(planner)
        setup.setup()
        calls = [0]

        def budget() -> bool:
            calls[0] += 1
            return calls[0] > iterations

        setup.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(budget)))
        return {"solved": bool(setup.haveExactSolutionPath()), "collisions": checker.collisions_found,
                "carves": len(carved), "voxels_carved": int(sum(carved)),
                "free_fraction": sampler.free_fraction, "sampler_used": sampler.check(planner).used}
    finally:
        pybullet.disconnect(client)


if __name__ == "__main__":
    print(main())
