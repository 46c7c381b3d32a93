"""Dual-arm ALOHA tasks (14-DoF joint position control)."""

# (name, entry point, max_episode_steps); the entry points are imported lazily by gym.make.
ALOHA_TASKS: list[tuple[str, str, int]] = [
    ("AlohaTransferCube-v0", "latent_gym.envs.aloha.tasks:AlohaTransferCubeEnv", 400),
    ("AlohaInsertion-v0", "latent_gym.envs.aloha.tasks:AlohaInsertionEnv", 400),
    ("AlohaLiftPot-v0", "latent_gym.envs.aloha.tasks:AlohaLiftPotEnv", 400),
    ("AlohaPressStapler-v0", "latent_gym.envs.aloha.tasks:AlohaPressStaplerEnv", 400),
    ("AlohaTurnSwitch-v0", "latent_gym.envs.aloha.robotwin:AlohaTurnSwitchEnv", 400),
    ("AlohaAdjustBottle-v0", "latent_gym.envs.aloha.robotwin:AlohaAdjustBottleEnv", 400),
    ("AlohaPlaceContainerPlate-v0", "latent_gym.envs.aloha.robotwin:AlohaPlaceContainerPlateEnv", 400),
    ("AlohaRotateQRCode-v0", "latent_gym.envs.aloha.robotwin:AlohaRotateQRCodeEnv", 400),
]
