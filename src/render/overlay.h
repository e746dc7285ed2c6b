// 2-D drawing into the read-back RGB image: a 5x7 bitmap font and filled rectangles. Done on the CPU
// after the 3-D pass because fixed-function OpenGL has no text, and pixels written here are exact
// (no filtering), which keeps frames bitwise reproducible.
#ifndef HSPH_RENDER_OVERLAY_H
#define HSPH_RENDER_OVERLAY_H

#include <stdint.h>

typedef struct overlay_image {
	uint8_t *rgb; // width * height * 3, rows top to bottom
	int width, height;
} overlay_image;

// Glyph cell of the font at scale 1, including one column and one row of spacing.
enum { OVERLAY_GLYPH_W = 6, OVERLAY_GLYPH_H = 8 };

void overlay_fill_rect(overlay_image *im, int x, int y, int w, int h, const float rgb[3]);
// Text with its top-left corner at (x, y), each font pixel drawn as scale x scale pixels, with a
// one-pixel dark outline so it reads on any background. Characters without a glyph draw as a box.
void overlay_text(overlay_image *im, int x, int y, int scale, const char *text, const float rgb[3]);
// Width in pixels of `text` at `scale`.
int overlay_text_width(const char *text, int scale);

#endif
