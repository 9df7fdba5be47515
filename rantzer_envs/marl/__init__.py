"""formation_v1 for existing MARL engines: a TorchRL ``EnvBase`` over the batched env and a BenchMARL task.

Needs the ``marl`` extra (``pip install 'rantzer-envs[marl]'``: TorchRL, TensorDict, BenchMARL); importing this
package imports none of them, its modules do.
"""
