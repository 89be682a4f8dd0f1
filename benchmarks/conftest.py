import jax

import ascent_jax

# As the command line does: one XLA host device per core, unless XLA_FLAGS is set.
ascent_jax.use_all_cores()
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_platforms", "cpu")
