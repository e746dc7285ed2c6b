#include "render/overlay.h"

#include <string.h>

// 5x7 glyphs, one string of 7 rows per character ('#' = ink). Only what the renderer prints: numbers,
// units and the legend words.
typedef struct glyph {
	char c;
	const char *rows[7];
} glyph;

static const glyph font[] = {
	{ '0', { ".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###." } },
	{ '1', { "..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###." } },
	{ '2', { ".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####" } },
	{ '3', { "####.", "....#", "....#", ".###.", "....#", "....#", "####." } },
	{ '4', { "...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#." } },
	{ '5', { "#####", "#....", "####.", "....#", "....#", "#...#", ".###." } },
	{ '6', { "..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###." } },
	{ '7', { "#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..." } },
	{ '8', { ".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###." } },
	{ '9', { ".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.." } },
	{ '.', { ".....", ".....", ".....", ".....", ".....", ".##..", ".##.." } },
	{ '-', { ".....", ".....", ".....", "#####", ".....", ".....", "....." } },
	{ '+', { ".....", "..#..", "..#..", "#####", "..#..", "..#..", "....." } },
	{ '=', { ".....", ".....", "#####", ".....", "#####", ".....", "....." } },
	{ '/', { "....#", "....#", "...#.", "..#..", ".#...", "#....", "#...." } },
	{ ':', { ".....", ".##..", ".##..", ".....", ".##..", ".##..", "....." } },
	{ ' ', { ".....", ".....", ".....", ".....", ".....", ".....", "....." } },
	{ 'a', { ".....", ".....", ".###.", "....#", ".####", "#...#", ".####" } },
	{ 'b', { "#....", "#....", "#.##.", "##..#", "#...#", "#...#", "####." } },
	{ 'd', { "....#", "....#", ".##.#", "#..##", "#...#", "#...#", ".####" } },
	{ 'e', { ".....", ".....", ".###.", "#...#", "#####", "#....", ".###." } },
	{ 'f', { "..##.", ".#..#", ".#...", "###..", ".#...", ".#...", ".#..." } },
	{ 'i', { "..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###." } },
	{ 'l', { ".##..", "..#..", "..#..", "..#..", "..#..", "..#..", ".###." } },
	{ 'm', { ".....", ".....", "##.#.", "#.#.#", "#.#.#", "#...#", "#...#" } },
	{ 'n', { ".....", ".....", "#.##.", "##..#", "#...#", "#...#", "#...#" } },
	{ 'o', { ".....", ".....", ".###.", "#...#", "#...#", "#...#", ".###." } },
	{ 'p', { ".....", ".....", "####.", "#...#", "####.", "#....", "#...." } },
	{ 'r', { ".....", ".....", "#.##.", "##..#", "#....", "#....", "#...." } },
	{ 's', { ".....", ".....", ".####", "#....", ".###.", "....#", "####." } },
	{ 't', { ".#...", ".#...", "###..", ".#...", ".#...", ".#..#", "..##." } },
	{ 'x', { ".....", ".....", "#...#", ".#.#.", "..#..", ".#.#.", "#...#" } },
};

static const glyph *find_glyph(char c)
{
	for (size_t i = 0; i < sizeof font / sizeof font[0]; ++i)
		if (font[i].c == c)
			return &font[i];
	return NULL;
}

static uint8_t to_byte(float v)
{
	v = v < 0.0f ? 0.0f : v > 1.0f ? 1.0f : v;
	return (uint8_t)(v * 255.0f + 0.5f);
}

void overlay_fill_rect(overlay_image *im, int x, int y, int w, int h, const float rgb[3])
{
	uint8_t c[3] = { to_byte(rgb[0]), to_byte(rgb[1]), to_byte(rgb[2]) };
	for (int j = y < 0 ? 0 : y; j < y + h && j < im->height; ++j)
		for (int i = x < 0 ? 0 : x; i < x + w && i < im->width; ++i)
			memcpy(im->rgb + 3 * ((size_t)j * (size_t)im->width + (size_t)i), c, 3);
}

int overlay_text_width(const char *text, int scale)
{
	return (int)strlen(text) * OVERLAY_GLYPH_W * scale;
}

// Is font pixel (col, row) of glyph g inked? Outside the 5x7 box it is not; no glyph: a hollow box.
static int inked(const glyph *g, int col, int row)
{
	if (col < 0 || col >= 5 || row < 0 || row >= 7)
		return 0;
	if (g == NULL)
		return col == 0 || col == 4 || row == 0 || row == 6;
	return g->rows[row][col] == '#';
}

static void draw_glyph_pass(overlay_image *im, int x, int y, int scale, const glyph *g, const float rgb[3], int outline)
{
	for (int row = -1; row <= 7; ++row) {
		for (int col = -1; col <= 5; ++col) {
			int ink = inked(g, col, row);
			if (outline) {
				// A dark halo: pixels next to ink that are not ink themselves.
				int near = 0;
				for (int dr = -1; dr <= 1 && !near; ++dr)
					for (int dc = -1; dc <= 1 && !near; ++dc)
						near = inked(g, col + dc, row + dr);
				if (ink || !near)
					continue;
			} else if (!ink) {
				continue;
			}
			overlay_fill_rect(im, x + col * scale, y + row * scale, scale, scale, rgb);
		}
	}
}

void overlay_text(overlay_image *im, int x, int y, int scale, const char *text, const float rgb[3])
{
	static const float halo[3] = { 0.0f, 0.0f, 0.0f };
	for (int pass = 0; pass < 2; ++pass) {
		int cx = x;
		for (const char *s = text; *s; ++s, cx += OVERLAY_GLYPH_W * scale)
			draw_glyph_pass(im, cx, y, scale, find_glyph(*s), pass == 0 ? halo : rgb, pass == 0);
	}
}
