// The scene reader's text and error helpers, shared by every file of the scene module (the reader,
// the key tables, the values, the plugin sections, the world builder). They call nothing else of it,
// so that the module's files do not call each other in a circle (docs/architecture.md).
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/alloc.h"
#include "io/scene_internal.h"

// ---------------------------------------------------------------------------------------------------
// Small helpers

int hsph__scene_is_blank(char c)
{
	return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

static char ascii_lower(char c)
{
	return c >= 'A' && c <= 'Z' ? (char)(c - 'A' + 'a') : c;
}

int hsph__scene_word_equals(const char *s, const char *lower_word)
{
	for (; *s && *lower_word; ++s, ++lower_word)
		if (ascii_lower(*s) != *lower_word)
			return 0;
	return *s == *lower_word;
}

char *hsph__scene_copy_string_n(const char *s, size_t n)
{
	char *c = hsph__mem_alloc(n + 1);
	if (c) {
		memcpy(c, s, n);
		c[n] = '\0';
	}
	return c;
}

void hsph__scene_copy_error(char *error, size_t size, const char *msg)
{
	if (error && size) {
		size_t n = strlen(msg);
		if (n >= size)
			n = size - 1;
		memcpy(error, msg, n);
		error[n] = '\0';
	}
}


// `items` (of *capacity elements of `size`) grown to hold count + 1, the new element zeroed; NULL after
// recording that memory ran out (the old array is then still valid).
void *hsph__scene_grow_items(parser *p, void *items, size_t count, size_t *capacity, size_t size)
{
	void *grown = hsph__array_grow(items, capacity, count + 1, size, 4);
	if (grown == NULL) {
		hsph__scene_fail_memory(p);
		return NULL;
	}
	items = grown;
	memset((char *)items + count * size, 0, size);
	return items;
}

// ---------------------------------------------------------------------------------------------------
// Errors. Every message starts with FILE:LINE: (FILE: where no line applies); only the first is kept.

int hsph__scene_fail_line(parser *p, hsph_result result, int line, const char *fmt, ...)
{
	if (p->result != HSPH_OK)
		return 0;
	p->result = result;
	int n = line > 0 ? snprintf(p->error, sizeof p->error, "%s:%d: ", p->file, line)
	                 : snprintf(p->error, sizeof p->error, "%s: ", p->file);
	if (n >= 0 && (size_t)n < sizeof p->error) {
		va_list ap;
		va_start(ap, fmt);
		vsnprintf(p->error + n, sizeof p->error - (size_t)n, fmt, ap);
		va_end(ap);
	}
	return 0;
}

// FILE:LINE: [SECTION] KEY = VALUE: what is wrong
int hsph__scene_fail_key(parser *p, hsph_result result, const char *fmt, ...)
{
	char what[ERROR_SIZE];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(what, sizeof what, fmt, ap);
	va_end(ap);
	if (p->section)
		return hsph__scene_fail_line(p, result, p->line, "[%s] %s = %s: %s", p->section_label, p->key, p->value, what);
	return hsph__scene_fail_line(p, result, p->line, "%s = %s: %s", p->key, p->value, what);
}

int hsph__scene_fail_memory(parser *p)
{
	return hsph__scene_fail_line(p, HSPH_ERROR_OUT_OF_MEMORY, p->line, "out of memory");
}
