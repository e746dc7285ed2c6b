// hsph_validation_plot(): a line plot of a case's profiles as a PNG, for docs/validation.md and
// `hemosph validate --out`. Deliberately small: axes, five ticks a side labelled with a 3x5 pixel
// font, the measured series as dots, the analytic ones as lines. The file is written by the tools' one
// PNG writer (tools/png/), which the CLI's snapshots use too.
#define _POSIX_C_SOURCE 200809L

#include "validate.h"
#include "../png/png_write.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { PLOT_W = 640, PLOT_H = 420, MARGIN_L = 70, MARGIN_R = 20, MARGIN_T = 20, MARGIN_B = 50 };

typedef struct canvas {
	unsigned char *rgb;
} canvas;

static void put(canvas *c, int x, int y, const unsigned char color[3])
{
	if (x < 0 || y < 0 || x >= PLOT_W || y >= PLOT_H)
		return;
	memcpy(c->rgb + 3 * ((size_t)y * PLOT_W + (size_t)x), color, 3);
}

static void line(canvas *c, int x0, int y0, int x1, int y1, const unsigned char color[3])
{
	int dx = abs(x1 - x0), dy = -abs(y1 - y0);
	int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1, err = dx + dy;
	for (;;) { // Bresenham
		put(c, x0, y0, color);
		if (x0 == x1 && y0 == y1)
			break;
		int e2 = 2 * err;
		if (e2 >= dy) { err += dy; x0 += sx; }
		if (e2 <= dx) { err += dx; y0 += sy; }
	}
}

// 3x5 glyphs, one row per 3 bits (MSB left), for the tick labels.
static const char glyph_chars[] = "0123456789.-e+";
static const unsigned char glyph_rows[][5] = {
	{ 7, 5, 5, 5, 7 }, { 2, 6, 2, 2, 7 }, { 7, 1, 7, 4, 7 }, { 7, 1, 7, 1, 7 }, { 5, 5, 7, 1, 1 },
	{ 7, 4, 7, 1, 7 }, { 7, 4, 7, 5, 7 }, { 7, 1, 1, 1, 1 }, { 7, 5, 7, 5, 7 }, { 7, 5, 7, 1, 7 },
	{ 0, 0, 0, 0, 2 }, { 0, 0, 7, 0, 0 }, { 0, 7, 5, 6, 7 }, { 0, 2, 7, 2, 0 },
};

static void text(canvas *c, int x, int y, const char *s, const unsigned char color[3])
{
	const int scale = 2;
	for (; *s; ++s, x += 4 * scale) {
		const char *at = strchr(glyph_chars, *s);
		if (!at)
			continue;
		const unsigned char *rows = glyph_rows[at - glyph_chars];
		for (int r = 0; r < 5; ++r)
			for (int b = 0; b < 3; ++b)
				if (rows[r] & (4 >> b))
					for (int sy = 0; sy < scale; ++sy)
						for (int sx = 0; sx < scale; ++sx)
							put(c, x + b * scale + sx, y + r * scale + sy, color);
	}
}

static void range_of(const double *v, int n, double *lo, double *hi)
{
	*lo = INFINITY;
	*hi = -INFINITY;
	for (int i = 0; i < n; ++i)
		if (isfinite(v[i])) {
			*lo = fmin(*lo, v[i]);
			*hi = fmax(*hi, v[i]);
		}
	if (!(*lo <= *hi)) {
		*lo = 0.0;
		*hi = 1.0;
	}
	if (*hi - *lo < 1e-300 + 1e-9 * fabs(*hi)) { // a flat series: give it some height
		*lo -= 0.5 * fmax(fabs(*lo), 1.0);
		*hi += 0.5 * fmax(fabs(*hi), 1.0);
	}
}

int hsph_validation_plot(const hsph_validation_options *opts, const char *name, const double *xs,
                         const double *const *ys, int series_count, int n)
{
	if (!opts->out_dir || n <= 0 || series_count <= 0)
		return 0;
	static const unsigned char black[3] = { 0, 0, 0 },
	                           grey[3] = { 200, 200, 200 };
	static const unsigned char colors[][3] = { { 200, 30, 30 }, { 30, 60, 200 }, { 20, 140, 40 },
	                                           { 150, 80, 0 }, { 120, 0, 150 } };
	canvas c = { malloc(3 * (size_t)PLOT_W * PLOT_H) };
	if (!c.rgb)
		return -1;
	memset(c.rgb, 255, 3 * (size_t)PLOT_W * PLOT_H);

	double x_lo, x_hi, y_lo = INFINITY, y_hi = -INFINITY;
	range_of(xs, n, &x_lo, &x_hi);
	for (int k = 0; k < series_count; ++k) {
		double lo, hi;
		range_of(ys[k], n, &lo, &hi);
		y_lo = fmin(y_lo, lo);
		y_hi = fmax(y_hi, hi);
	}
	double pad = 0.05 * (y_hi - y_lo);
	y_lo -= pad;
	y_hi += pad;
	const int x0 = MARGIN_L, x1 = PLOT_W - MARGIN_R, y0 = PLOT_H - MARGIN_B, y1 = MARGIN_T;
#define PX(x) (x0 + (int)lround(((x) - x_lo) / (x_hi - x_lo) * (x1 - x0)))
#define PY(y) (y0 - (int)lround(((y) - y_lo) / (y_hi - y_lo) * (y0 - y1)))
	for (int t = 0; t <= 4; ++t) { // grid and tick labels
		char label[32];
		double xv = x_lo + (x_hi - x_lo) * t / 4.0, yv = y_lo + (y_hi - y_lo) * t / 4.0;
		line(&c, PX(xv), y0, PX(xv), y1, grey);
		line(&c, x0, PY(yv), x1, PY(yv), grey);
		snprintf(label, sizeof label, "%.3g", xv);
		text(&c, PX(xv) - 12, y0 + 8, label, black);
		snprintf(label, sizeof label, "%.3g", yv);
		text(&c, 4, PY(yv) - 5, label, black);
	}
	line(&c, x0, y0, x1, y0, black);
	line(&c, x0, y0, x0, y1, black);
	line(&c, x1, y0, x1, y1, black);
	line(&c, x0, y1, x1, y1, black);
	for (int k = series_count - 1; k >= 0; --k) {
		const unsigned char *color = colors[k % 5];
		for (int i = 0; i < n; ++i) {
			if (!isfinite(ys[k][i]) || !isfinite(xs[i]))
				continue;
			int px = PX(xs[i]), py = PY(ys[k][i]);
			if (k == 0) {
				for (int d = -2; d <= 2; ++d) { // a dot: the measured series
					line(&c, px - 2, py + d, px + 2, py + d, color);
				}
			} else if (i > 0 && isfinite(ys[k][i - 1]) && isfinite(xs[i - 1])) {
				line(&c, PX(xs[i - 1]), PY(ys[k][i - 1]), px, py, color);
			}
		}
	}
#undef PX
#undef PY
	char path[4096];
	snprintf(path, sizeof path, "%s/%s", opts->out_dir, name);
	char error[512];
	int rc = hsph_png_write(path, c.rgb, PLOT_W, PLOT_H, error, sizeof error);
	if (rc != 0 && opts->log)
		fprintf(opts->log, "validate: %s\n", error);
	free(c.rgb);
	return rc;
}
