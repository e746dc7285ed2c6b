// windkessel: a two-element Windkessel model of the arterial tree that drives a wound's bleeding.
//
// The arteries are one compliance C (m^3/Pa) filled by the heart and drained through the peripheral
// resistance R (Pa s/m^3) into the veins at P_venous, and through the wound resistance R_wound into
// the outside at P_outside:
//
//     C dP/dt = s(V) q(t) - (P - P_venous) / R - Q_wound,   Q_wound = max(0, (P - P_outside) / R_wound)
//
// q(t) is the heart's ejection: a half sine over the systolic fraction of each beat that ejects
// stroke_volume per beat (zero in diastole). s(V) = V / V_0 lowers the stroke volume in proportion to
// the blood volume V that is left (a linearised Frank-Starling law: less venous return, less ejected),
// and V = V_0 - (volume lost through the wound). So a bleed lowers the pressure twice: directly
// through Q_wound, and by emptying the circulation, which lowers the cardiac output: the haemorrhage
// loop. The wound's emitter (a [emitter NAME] of the scene) gets Q_wound as its rate.
//
// Integration, once per world step [t, t + dt] (a post-step callback):
// - Q_wound is held at its value at t. It is the rate the emitter used during the step (set at the
//   end of the previous one), so the volume the model loses is exactly what the emitter was asked
//   to emit: lost += Q_wound dt.
// - The heart's inflow enters as its exact mean over the step, from the closed-form integral of q.
// - With both held, the ODE is linear with time constant RC, and is integrated exactly:
//   P(t + dt) = P_inf + (P(t) - P_inf) exp(-dt / RC),  P_inf = P_venous + R (s q_mean - Q_wound).
//   It is stable for any step, and exact for the RC decay of a heart at rest.
// The only approximation is Q_wound held over a step: a relative error of order dt / (R_wound C).
//
// Built as a plugin (plugin.h): it uses the library only through the table it is handed.
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <hemosph/plugin.h>

#define PI 3.14159265358979323846
#define MMHG 133.322387415 // Pa

typedef struct windkessel {
	const hsph_plugin_api *api;
	int host_memory;          // allocated with api->mem_calloc (else calloc)
	hsph_world *world;
	int has_emitter;
	hsph_emitter_id emitter;
	double compliance;        // C, m^3/Pa
	double resistance;        // R, Pa s/m^3
	double wound_resistance;  // R_wound, Pa s/m^3
	double heart_rate;        // beats per minute
	double stroke_volume;     // m^3 per beat at the full blood volume
	double systolic_fraction; // of a beat
	double venous_pressure;   // Pa
	double outside_pressure;  // Pa
	double blood_volume0;     // V_0, m^3
	double pressure;          // P, Pa
	double lost_volume;       // m^3 through the wound
	double wound_rate;        // m^3/s: the emitter's rate for the next step
	double inflow_rate;       // m^3/s: the heart's mean output over the last step
	double ejected_volume;    // m^3 in total
} windkessel;

// Volume ejected per beat (without the blood-volume factor) from the start of beat up to t.
static double ejected_until(const windkessel *k, double t)
{
	if (k->heart_rate <= 0.0 || k->stroke_volume <= 0.0 || t <= 0.0)
		return 0.0;
	double period = 60.0 / k->heart_rate;
	double systole = k->systolic_fraction * period;
	double beats = floor(t / period);
	double tau = t - beats * period;
	double partial = tau >= systole ? 1.0 : 0.5 * (1.0 - cos(PI * tau / systole));
	return k->stroke_volume * (beats + partial);
}

static void set_wound_rate(windkessel *k)
{
	double left = k->blood_volume0 - k->lost_volume;
	double q = (k->pressure - k->outside_pressure) / k->wound_resistance;
	k->wound_rate = k->has_emitter && left > 0.0 && q > 0.0 ? q : 0.0;
	if (k->has_emitter)
		k->api->emitter_set_rate(k->world, k->emitter, k->wound_rate);
}

static void on_post_step(hsph_world *world, hsph_step_phase phase, double time, double dt, void *user)
{
	windkessel *k = user;
	(void)world;
	(void)phase;
	if (!(dt > 0.0))
		return;
	double left = k->blood_volume0 - k->lost_volume;
	double starling = left > 0.0 ? left / k->blood_volume0 : 0.0;
	double ejected = starling * (ejected_until(k, time + dt) - ejected_until(k, time));
	k->inflow_rate = ejected / dt;
	k->ejected_volume += ejected;
	double rc = k->resistance * k->compliance;
	double p_inf = k->venous_pressure + k->resistance * (k->inflow_rate - k->wound_rate);
	k->pressure = p_inf + (k->pressure - p_inf) * exp(-dt / rc);
	k->lost_volume += k->wound_rate * dt;
	set_wound_rate(k);
}

static const char *const known_keys[] = {
	"emitter", "compliance", "resistance", "wound_resistance", "heart_rate", "stroke_volume",
	"systolic_fraction", "initial_pressure", "venous_pressure", "outside_pressure", "blood_volume",
};

static hsph_result create(const hsph_plugin_api *api, hsph_world *world, const hsph_plugin_config *config,
                          void **out_user, char *error, size_t error_size)
{
	hsph_result r = api->config_check_keys(config, known_keys, sizeof known_keys / sizeof known_keys[0], error,
	                                       error_size);
	if (r != HSPH_OK)
		return r;
	// The host's allocator where the library's table has it (ABI 1.1), as the library's own memory.
	const int host_memory = HSPH_PLUGIN_API_HAS(api, mem_calloc);
	windkessel *k = host_memory ? api->mem_calloc(1, sizeof *k) : calloc(1, sizeof *k);
	if (k == NULL)
		return HSPH_ERROR_OUT_OF_MEMORY;
	k->host_memory = host_memory;
	*out_user = k;
	k->api = api;
	k->world = world;
	// Defaults: an adult at rest. C = 1.5 ml/mmHg and R = 1 mmHg s/ml give RC = 1.5 s; 72 beats of
	// 70 ml give 5 l/min and a mean pressure near 84 mmHg; a wound of 20 mmHg s/ml bleeds ~5 ml/s.
	struct { const char *key; double *out, fallback, min, max; const char *unit; } number[] = {
		{ "compliance", &k->compliance, 1.5e-6 / MMHG, 1e-15, 1.0, "m^3/Pa" },
		{ "resistance", &k->resistance, 1.0 * MMHG / 1e-6, 1.0, 1e15, "Pa s/m^3" },
		{ "wound_resistance", &k->wound_resistance, 20.0 * MMHG / 1e-6, 1.0, 1e18, "Pa s/m^3" },
		{ "heart_rate", &k->heart_rate, 72.0, 0.0, 600.0, "1/min" },
		{ "stroke_volume", &k->stroke_volume, 70e-6, 0.0, 1.0, "m^3" },
		{ "systolic_fraction", &k->systolic_fraction, 1.0 / 3.0, 1e-3, 1.0, NULL },
		{ "initial_pressure", &k->pressure, 100.0 * MMHG, -1e7, 1e7, "Pa" },
		{ "venous_pressure", &k->venous_pressure, 0.0, -1e7, 1e7, "Pa" },
		{ "outside_pressure", &k->outside_pressure, 0.0, -1e7, 1e7, "Pa" },
		{ "blood_volume", &k->blood_volume0, 5e-3, 1e-12, 1.0, "m^3" },
	};
	for (size_t i = 0; i < sizeof number / sizeof number[0]; ++i) {
		r = api->config_get_double(config, number[i].key, number[i].fallback, number[i].min, number[i].max,
		                           number[i].unit, number[i].out, error, error_size);
		if (r != HSPH_OK)
			return r;
	}
	if (api->config_get(config, "emitter")) {
		r = api->config_find_emitter(config, "emitter", &k->emitter, error, error_size);
		if (r != HSPH_OK)
			return r;
		hsph_emitter_stats stats;
		if (api->emitter_get_stats(world, k->emitter, &stats, sizeof stats) != HSPH_OK) {
			api->config_message(config, "emitter", "the world has no such emitter", error, error_size);
			return HSPH_ERROR_NOT_FOUND;
		}
		k->has_emitter = 1;
	}
	r = api->world_add_step_callback(world, HSPH_STEP_POST, on_post_step, k, NULL);
	if (r != HSPH_OK)
		return r;
	set_wound_rate(k); // the first step bleeds at the initial pressure
	return HSPH_OK;
}

static void destroy(void *user)
{
	windkessel *k = user;
	if (k != NULL && k->host_memory)
		k->api->mem_free(k);
	else
		free(k);
}

static hsph_result get_value(void *user, const char *name, double *out)
{
	const windkessel *k = user;
	struct { const char *name; double value; } values[] = {
		{ "pressure", k->pressure },                            // Pa
		{ "pressure_mmhg", k->pressure / MMHG },                // mmHg
		{ "blood_volume", k->blood_volume0 - k->lost_volume },  // m^3 left
		{ "lost_volume", k->lost_volume },                      // m^3
		{ "wound_rate", k->wound_rate },                        // m^3/s, for the next step
		{ "inflow_rate", k->inflow_rate },                      // m^3/s, mean of the last step
		{ "ejected_volume", k->ejected_volume },                // m^3
		{ "time_constant", k->resistance * k->compliance },     // s
	};
	for (size_t i = 0; i < sizeof values / sizeof values[0]; ++i)
		if (strcmp(values[i].name, name) == 0) {
			*out = values[i].value;
			return HSPH_OK;
		}
	return HSPH_ERROR_NOT_FOUND;
}

static const hsph_plugin_descriptor descriptor = {
	sizeof(hsph_plugin_descriptor), HSPH_PLUGIN_ABI_VERSION, "windkessel", "1.0.0", create, destroy, get_value,
};

HSPH_PLUGIN_EXPORT const hsph_plugin_descriptor *hsph_plugin_entry(const hsph_plugin_api *api);
HSPH_PLUGIN_EXPORT const hsph_plugin_descriptor *hsph_plugin_entry(const hsph_plugin_api *api)
{
	// Everything used is in the table since ABI 1.0 (2.0 typed the emitter ids); its last member of 1.0 being
	// there means all of it is.
	if (!HSPH_PLUGIN_API_HAS(api, config_message) || HSPH_PLUGIN_ABI_MAJOR_OF(api->abi_version) != HSPH_PLUGIN_ABI_MAJOR)
		return NULL;
	return &descriptor;
}
