// clotting: blood that has been outside the vessel for a while thickens.
//
// Every particle carries an `age` attribute (s): the time since it appeared in the world (emitted by
// a wound's emitter, added by the host, or present when the plugin was loaded) or, when a vessel box
// is given, since it last left that box (a particle inside the vessel has age 0: flowing blood does
// not clot). Its dynamic viscosity follows the age,
//
//     linear (default):  mu = mu_0 (1 + (factor - 1) min(1, age / clot_time))
//     exponential:       mu = mu_0 min(factor, exp(age / clot_time))
//
// where mu_0 is the particle's own viscosity when the plugin first saw it (its liquid's, kept in a
// second attribute `clot_base_viscosity`), so a saline particle thickens from saline's viscosity.
// Both reach factor mu_0 and stay there: the linear law at clot_time, the exponential one at
// clot_time ln(factor). The ages and viscosities are updated in a post-step callback, so a particle
// emitted at the end of a step starts at age 0 and is dt older after each later step.
//
// A factor of 100 on blood (3.5 mPa s) is 0.35 Pa s: the explicit viscous step limit 0.125 h^2 rho / mu
// then shrinks by 100, so keep the factor moderate at fine spacings or let the world take adaptive steps.
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <hemosph/plugin.h>

enum { MODEL_LINEAR = 0, MODEL_EXPONENTIAL = 1 };

typedef struct clotting {
	const hsph_plugin_api *api;
	int host_memory;          // allocated with api->mem_calloc (else calloc)
	double clot_time;         // s
	double factor;            // mu_max / mu_0
	int model;
	int has_vessel;
	float vessel_min[3], vessel_max[3]; // m
	uint32_t age, base;       // attribute indices
} clotting;

static float viscosity_at(const clotting *c, float base, float age)
{
	double x = age / c->clot_time;
	if (c->model == MODEL_EXPONENTIAL)
		return (float)(base * fmin(c->factor, exp(x)));
	return (float)(base * (1.0 + (c->factor - 1.0) * fmin(1.0, x)));
}

static int in_vessel(const clotting *c, float x, float y, float z)
{
	return c->has_vessel && x >= c->vessel_min[0] && x <= c->vessel_max[0] && y >= c->vessel_min[1] &&
	       y <= c->vessel_max[1] && z >= c->vessel_min[2] && z <= c->vessel_max[2];
}

// Age every particle by dt (0: only take in the new ones) and write its viscosity.
static void update(clotting *c, hsph_world *world, float dt)
{
	float *age = NULL, *base = NULL, *mu = NULL;
	size_t n_age = 0, n_base = 0, n_mu = 0;
	hsph_particle_view view;
	if (c->api->world_attribute_values(world, c->age, &age, &n_age) != HSPH_OK ||
	    c->api->world_attribute_values(world, c->base, &base, &n_base) != HSPH_OK ||
	    c->api->world_viscosity_values(world, &mu, &n_mu) != HSPH_OK ||
	    c->api->world_get_particles(world, &view, sizeof view) != HSPH_OK)
		return;
	size_t n = view.count;
	if (n_age < n || n_base < n || n_mu < n)
		return;
	for (size_t i = 0; i < n; ++i) {
		if (age[i] < 0.0f) { // new: the attribute's initial value
			base[i] = mu[i];
			age[i] = 0.0f;
		} else if (in_vessel(c, view.x[i], view.y[i], view.z[i])) {
			age[i] = 0.0f;
		} else {
			age[i] += dt;
		}
		mu[i] = viscosity_at(c, base[i], age[i]);
	}
}

static void on_post_step(hsph_world *world, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)phase;
	(void)time;
	update(user, world, (float)dt);
}

static hsph_result read_box(const hsph_plugin_api *api, const hsph_plugin_config *config, const char *key,
                            float out[3], char *error, size_t error_size)
{
	const char *v = api->config_get(config, key);
	double a[3];
	char tail;
	if (sscanf(v, "%lf %lf %lf %c", &a[0], &a[1], &a[2], &tail) != 3) {
		api->config_message(config, key, "expected three numbers x y z (m)", error, error_size);
		return HSPH_ERROR_PARSE;
	}
	for (int k = 0; k < 3; ++k)
		out[k] = (float)a[k];
	return HSPH_OK;
}

static const char *const known_keys[] = { "clot_time", "factor", "model", "vessel_min", "vessel_max" };

static hsph_result create(const hsph_plugin_api *api, hsph_world *world, const hsph_plugin_config *config,
                          void **out_user, char *error, size_t error_size)
{
	hsph_result r = api->config_check_keys(config, known_keys, sizeof known_keys / sizeof known_keys[0], error,
	                                       error_size);
	if (r != HSPH_OK)
		return r;
	// The host's allocator where the library's table has it (ABI 1.1), as the library's own memory.
	const int host_memory = HSPH_PLUGIN_API_HAS(api, mem_calloc);
	clotting *c = host_memory ? api->mem_calloc(1, sizeof *c) : calloc(1, sizeof *c);
	if (c == NULL)
		return HSPH_ERROR_OUT_OF_MEMORY;
	c->host_memory = host_memory;
	*out_user = c;
	c->api = api;
	// Whole blood outside the vessel gels within minutes; the default is quicker, for a trainer.
	if ((r = api->config_get_double(config, "clot_time", 30.0, 1e-6, 1e9, "s", &c->clot_time, error, error_size)) ||
	    (r = api->config_get_double(config, "factor", 50.0, 1.0, 1e6, NULL, &c->factor, error, error_size)))
		return r;
	const char *model = api->config_get(config, "model");
	if (model && strcmp(model, "exponential") == 0)
		c->model = MODEL_EXPONENTIAL;
	else if (model && strcmp(model, "linear") != 0) {
		api->config_message(config, "model", "expected linear or exponential", error, error_size);
		return HSPH_ERROR_PARSE;
	}
	int has_min = api->config_get(config, "vessel_min") != NULL, has_max = api->config_get(config, "vessel_max") != NULL;
	if (has_min != has_max) {
		api->config_message(config, has_min ? "vessel_min" : "vessel_max", "vessel_min and vessel_max go together",
		                    error, error_size);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (has_min) {
		if ((r = read_box(api, config, "vessel_min", c->vessel_min, error, error_size)) ||
		    (r = read_box(api, config, "vessel_max", c->vessel_max, error, error_size)))
			return r;
		c->has_vessel = 1;
	}
	// -1: a particle the plugin has not seen yet (update() takes its viscosity as mu_0).
	if ((r = api->world_add_attribute(world, "age", -1.0f, &c->age)) != HSPH_OK ||
	    (r = api->world_add_attribute(world, "clot_base_viscosity", 0.0f, &c->base)) != HSPH_OK) {
		snprintf(error, error_size, "clotting: %s", api->world_last_error(world));
		return r;
	}
	update(c, world, 0.0f); // the particles already there are born now
	return api->world_add_step_callback(world, HSPH_STEP_POST, on_post_step, c, NULL);
}

static void destroy(void *user)
{
	clotting *c = user;
	if (c != NULL && c->host_memory)
		c->api->mem_free(c);
	else
		free(c);
}

static hsph_result get_value(void *user, const char *name, double *out)
{
	const clotting *c = user;
	if (strcmp(name, "clot_time") == 0)
		*out = c->clot_time;
	else if (strcmp(name, "factor") == 0)
		*out = c->factor;
	else
		return HSPH_ERROR_NOT_FOUND;
	return HSPH_OK;
}

static const hsph_plugin_descriptor descriptor = {
	sizeof(hsph_plugin_descriptor), HSPH_PLUGIN_ABI_VERSION, "clotting", "1.0.0", create, destroy, get_value,
};

HSPH_PLUGIN_EXPORT const hsph_plugin_descriptor *hsph_plugin_entry(const hsph_plugin_api *api);
HSPH_PLUGIN_EXPORT const hsph_plugin_descriptor *hsph_plugin_entry(const hsph_plugin_api *api)
{
	if (!HSPH_PLUGIN_API_HAS(api, config_message) || HSPH_PLUGIN_ABI_MAJOR_OF(api->abi_version) != HSPH_PLUGIN_ABI_MAJOR)
		return NULL;
	return &descriptor;
}
