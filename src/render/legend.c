// What is printed over a frame: the simulated time in the top-left corner and, on the right, the
// colour bar of the speed ramp with its end values and whether its scale is fixed (or the phase
// swatches).
#include <stdio.h>

#include "render/overlay.h"
#include "render/render_internal.h"

static const float text_color[3] = { 0.95f, 0.95f, 0.95f };

// Integer scale of the text: 1 below 400 pixels of height, 2 up to 1000, then 3.
static int text_scale(int height)
{
	return height < 400 ? 1 : height < 1000 ? 2 : 3;
}

// Under the bar, whether its colours mean the same speed in every frame: "fixed" when the settings
// give speed_max (hemosph run sets it for a run's pictures), "per frame" when each frame's fastest
// particle sets it.
static void speed_bar(overlay_image *im, int scale, float speed_max, int fixed)
{
	char label[32];
	snprintf(label, sizeof label, "%.3g m/s", (double)speed_max);
	const char *note = fixed ? "fixed" : "per frame";
	int bar_w = 10 * scale, bar_h = im->height / 3;
	// Right-aligned 8 scale-pixels from the edge, as wide as its widest text: the bar with the end
	// labels beside it, or the title and the note above and below it (all start at the bar's left).
	int labels = overlay_text_width(label, scale);
	if (overlay_text_width("0 m/s", scale) > labels)
		labels = overlay_text_width("0 m/s", scale);
	int width = bar_w + 4 * scale + labels;
	if (overlay_text_width(note, scale) > width)
		width = overlay_text_width(note, scale);
	int x = im->width - 8 * scale - width;
	int y = (im->height - bar_h) / 2;
	static const float frame[3] = { 0.0f, 0.0f, 0.0f };
	overlay_fill_rect(im, x - 1, y - 1, bar_w + 2, bar_h + 2, frame);
	for (int row = 0; row < bar_h; ++row) {
		float rgb[3];
		// Top row: speed_max (yellow), bottom row: 0 (red).
		hsph_render_speed_color(speed_max * (float)(bar_h - 1 - row) / (float)(bar_h > 1 ? bar_h - 1 : 1),
		                        speed_max, rgb);
		overlay_fill_rect(im, x, y + row, bar_w, 1, rgb);
	}
	int tx = x + bar_w + 4 * scale;
	overlay_text(im, tx, y, scale, label, text_color);
	overlay_text(im, tx, y + bar_h - 7 * scale, scale, "0 m/s", text_color);
	overlay_text(im, x, y - 10 * scale, scale, "speed", text_color);
	overlay_text(im, x, y + bar_h + 4 * scale, scale, note, text_color);
}

static void phase_swatches(overlay_image *im, int scale)
{
	static const char *names[2] = { "blood", "saline" };
	int x = im->width - 8 * OVERLAY_GLYPH_W * scale - 16 * scale;
	int y = im->height / 2 - 10 * scale;
	for (int k = 0; k < 2; ++k) {
		overlay_fill_rect(im, x, y + 12 * scale * k, 8 * scale, 8 * scale, hsph__render_phase_colors[k]);
		overlay_text(im, x + 12 * scale, y + 12 * scale * k, scale, names[k], text_color);
	}
}

void hsph__render_draw_legend(hsph_renderer *rd, const hsph_render_scene *scene, float speed_max)
{
	overlay_image im = { rd->rgb, rd->width, rd->height };
	int scale = text_scale(rd->height);
	char t[48];
	snprintf(t, sizeof t, "t = %.4f s", scene->time);
	overlay_text(&im, 8 * scale, 6 * scale, scale, t, text_color);
	if (scene->particle_count == 0 || !rd->settings.draw_particles)
		return;
	if (rd->settings.color_by == HSPH_RENDER_COLOR_PHASE)
		phase_swatches(&im, scale);
	else
		speed_bar(&im, scale, speed_max, rd->settings.speed_max > 0.0f);
}
