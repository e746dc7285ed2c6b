// Plugin loader (include/hemosph/plugin.h): the function table handed to plugins, dlopen/dlsym, the
// version checks, and the teardown at world destruction.
#ifndef HSPH_PLUGIN_H
#define HSPH_PLUGIN_H

#include "hemosph/plugin.h"
#include "world/world.h"

// Destroy every plugin of the world (last loaded first), then close their shared objects. Called by
// hsph_world_destroy() before anything else of the world is freed, so that a plugin's destroy may
// still read the world.
void hsph__plugins_destroy(hsph_world *w);

#endif
