"""An SB3 vector env acting in a decoder's latent action space, decoding all sub-envs in one batch."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from latent_gym.wrappers.latent_action_space import _as_decoder, _Decoding


class LatentActionVecEnv(VecEnvWrapper):
    """The SB3 counterpart of :class:`latent_gym.wrappers.vector.LatentActionSpace`.

    stable-baselines3's vector envs are not Gymnasium ones, so SB3 agents get this wrapper: the
    action space is ``Box(-1, 1, (d_z,))`` (with a ``basis``, a
    :class:`~latent_gym.decoders.LatentBasis`, ``(k,)``) and ``step_async`` maps the latent
    actions of all sub-envs through the basis and the decoder in one call each, clips them to the
    physical bounds and steps ``venv``. The decoder must not read frames (state-observation RL
    renders none).
    """

    def __init__(self, venv: VecEnv, decoder, basis=None):
        decoder = _as_decoder(decoder)
        if decoder.condition_on_obs:
            raise ValueError(
                "this decoder reads frames o_t (condition_on_obs=True) and state-observation RL renders none: "
                "fit one without --condition-on-obs"
            )
        self._decoding = _Decoding(None, decoder, venv.action_space, "pixels", None, vector=True, basis=basis)
        self.decoder, self.basis = self._decoding.decoder, self._decoding.basis
        super().__init__(venv, action_space=self._decoding.latent_action_space)

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(self._decoding.physical(np.asarray(actions, dtype=np.float32)))

    def step_wait(self):
        return self.venv.step_wait()

    def reset(self):
        return self.venv.reset()
