// The renderer's colours: the speed scale and the phases' colours, read by the particle pass
// (render.c) and the legend (legend.c), so that the legend shows exactly what the pass draws.
#include "hemosph/render.h"
#include "render/render_internal.h"

void hsph_render_speed_color(float speed, float speed_max, float rgb[3])
{
	float t = speed_max > 0.0f ? speed / speed_max : 0.0f;
	t = !(t > 0.0f) ? 0.0f : t > 1.0f ? 1.0f : t;
	// Red through orange to yellow, like the paper's fig. 1: green rises with speed.
	rgb[0] = 1.0f;
	rgb[1] = t;
	rgb[2] = 0.05f * t;
}

const float hsph__render_phase_colors[2][3] = {
	{ 0.72f, 0.04f, 0.04f }, // blood
	{ 0.45f, 0.70f, 1.00f }, // saline
};
