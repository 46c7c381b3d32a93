"""Franka Panda tasks (7-DoF end-effector delta control)."""

# (name, entry point, max_episode_steps); the entry points are imported lazily by gym.make.
# Horizons leave the human-paced experts (benchmarks/results/expert_success_franka.md) room for a retry.
FRANKA_TASKS: list[tuple[str, str, int]] = [
    ("FrankaLiftCube-v0", "latent_gym.envs.franka.pick_place:FrankaLiftCubeEnv", 250),
    ("FrankaPlaceBlock-v0", "latent_gym.envs.franka.pick_place:FrankaPlaceBlockEnv", 450),
    ("FrankaStackBlocks-v0", "latent_gym.envs.franka.pick_place:FrankaStackBlocksEnv", 450),
    ("FrankaOpenDrawer-v0", "latent_gym.envs.franka.drawer:FrankaOpenDrawerEnv", 250),
    ("FrankaCloseDrawer-v0", "latent_gym.envs.franka.drawer:FrankaCloseDrawerEnv", 250),
    ("FrankaStackBowls-v0", "latent_gym.envs.franka.pick_place:FrankaStackBowlsEnv", 450),
    ("FrankaPlaceBlockInDrawer-v0", "latent_gym.envs.franka.drawer:FrankaPlaceBlockInDrawerEnv", 450),
    ("FrankaOpenDrawerPlaceBlock-v0", "latent_gym.envs.franka.drawer:FrankaOpenDrawerPlaceBlockEnv", 700),
    ("FrankaPushBlock-v0", "latent_gym.envs.franka.push:FrankaPushBlockEnv", 300),
    ("FrankaPressButton-v0", "latent_gym.envs.franka.push:FrankaPressButtonEnv", 200),
]
