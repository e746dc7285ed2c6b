// Time-series indexes of numbered dumps: ParaView's .pvd (a VTK XML Collection) or its .series JSON
// ("file-series-version" 1.0, for legacy .vtk files, which hold no time ParaView reads); the
// hsph_series functions of hemosph/io.h.
//
// A format module with no world in it. The index is rewritten whole after every entry, under a
// temporary name and renamed into place, so that a run stopped at any moment (a crash, a signal, a full
// disk) leaves a valid index listing the files written until then. The cost is the index's size at
// each dump, tens of bytes per entry: 1000 dumps rewrite about 40 MB in all.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/io.h"
#include "base/alloc.h"
#include "io/io_file.h"
#include "base/message.h"

struct hsph_series {
	char *path;
	int json;                 // 1: .series JSON, 0: .pvd
	char *text;               // the entries as they go into the file (JSON: with the separating commas)
	size_t len, cap;
	size_t count;
	char *tmp;                // name buffer of the temporary file
	size_t tmp_size;
};

static int ends_with(const char *s, const char *suffix)
{
	size_t n = strlen(s), m = strlen(suffix);
	return n >= m && strcmp(s + n - m, suffix) == 0;
}

static int append(hsph_series *s, const char *text, size_t n)
{
	if (s->len + n + 1 > s->cap) {
		size_t cap = s->cap ? s->cap : 1024;
		while (cap < s->len + n + 1)
			cap *= 2;
		char *p = hsph__mem_realloc(s->text, cap);
		if (p == NULL)
			return -1;
		s->text = p;
		s->cap = cap;
	}
	memcpy(s->text + s->len, text, n);
	s->len += n;
	s->text[s->len] = '\0';
	return 0;
}

static int append_str(hsph_series *s, const char *text)
{
	return append(s, text, strlen(text));
}

// The file name, escaped for an XML attribute or a JSON string. Control characters are refused before
// this is called, so every character has a printable escape.
static int append_escaped(hsph_series *s, const char *name)
{
	for (const char *p = name; *p; ++p) {
		const char *e = NULL;
		if (s->json)
			e = *p == '"' ? "\\\"" : *p == '\\' ? "\\\\" : NULL;
		else
			e = *p == '&' ? "&amp;" : *p == '<' ? "&lt;" : *p == '>' ? "&gt;" : *p == '"' ? "&quot;" : NULL;
		if (append(s, e ? e : p, e ? strlen(e) : 1) != 0)
			return -1;
	}
	return 0;
}

static hsph_result write_index(hsph_series *s, char *error, size_t error_size)
{
	int err = 0;
	FILE *f = hsph__io_open_temp(s->path, s->tmp, s->tmp_size, &err);
	if (f == NULL) {
		hsph__message(error, error_size, "%s: cannot create temporary file %s: %s", s->path, s->tmp, strerror(err));
		return HSPH_ERROR_IO;
	}
	const char *head = s->json ? "{\n  \"file-series-version\" : \"1.0\",\n  \"files\" : [\n"
	                           : "<?xml version=\"1.0\"?>\n"
	                             "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
	                             "  <Collection>\n";
	const char *tail = s->json ? (s->count ? "\n  ]\n}\n" : "  ]\n}\n") : "  </Collection>\n</VTKFile>\n";
	errno = 0;
	if (fputs(head, f) == EOF || fwrite(s->text, 1, s->len, f) != s->len || fputs(tail, f) == EOF)
		err = errno ? errno : EIO;
	return hsph__io_commit_temp(f, err, s->tmp, s->path, error, error_size);
}

void hsph_series_close(hsph_series *s)
{
	if (s == NULL)
		return;
	hsph__mem_free(s->path);
	hsph__mem_free(s->text);
	hsph__mem_free(s->tmp);
	hsph__mem_free(s);
}

hsph_result hsph_series_open(const char *path, hsph_series **out, char *error, size_t error_size)
{
	if (out != NULL)
		*out = NULL;
	if (path == NULL || out == NULL) {
		hsph__message(error, error_size, "hsph_series_open: %s is NULL", path == NULL ? "path" : "out");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	int json = ends_with(path, ".series");
	if (!json && !ends_with(path, ".pvd")) {
		hsph__message(error, error_size, "%s: an index is named NAME.pvd (VTK XML files) or NAME.series (ParaView's "
		              "JSON, e.g. particles.vtk.series for legacy files)", path);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	hsph_series *s = hsph__mem_calloc(1, sizeof *s);
	size_t n = strlen(path);
	if (s == NULL || (s->path = hsph__mem_alloc(n + 1)) == NULL ||
	    (s->tmp = hsph__mem_alloc(s->tmp_size = n + 48)) == NULL || append(s, "", 0) != 0) {
		hsph_series_close(s);
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	memcpy(s->path, path, n + 1);
	s->json = json;
	// Written at once, so that a run whose first dump fails still leaves a valid (empty) index.
	hsph_result r = write_index(s, error, error_size);
	if (r != HSPH_OK) {
		hsph_series_close(s);
		return r;
	}
	*out = s;
	return HSPH_OK;
}

hsph_result hsph_series_add(hsph_series *s, double time, const char *file, char *error, size_t error_size)
{
	if (s == NULL || file == NULL) {
		hsph__message(error, error_size, "hsph_series_add: %s is NULL", s == NULL ? "series" : "file");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (!isfinite(time)) {
		hsph__message(error, error_size, "%s: time %g s of %s is not a finite number", s->path, time, file);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (file[0] == '\0') {
		hsph__message(error, error_size, "%s: empty file name", s->path);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	for (const char *p = file; *p; ++p)
		if ((unsigned char)*p < 0x20 || *p == 0x7f) {
			hsph__message(error, error_size, "%s: file name '%s' has a control character (byte %d)", s->path, file,
			              (int)(unsigned char)*p);
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
	char t[40];
	hsph__io_format_double(t, sizeof t, time);
	size_t len = s->len;
	int bad;
	if (s->json)
		bad = append_str(s, s->count ? ",\n    { \"name\" : \"" : "    { \"name\" : \"") != 0 ||
		      append_escaped(s, file) != 0 || append_str(s, "\", \"time\" : ") != 0 || append_str(s, t) != 0 ||
		      append_str(s, " }") != 0;
	else
		bad = append_str(s, "    <DataSet timestep=\"") != 0 || append_str(s, t) != 0 ||
		      append_str(s, "\" part=\"0\" file=\"") != 0 || append_escaped(s, file) != 0 || append_str(s, "\"/>\n") != 0;
	if (bad) {
		s->len = len;
		s->text[len] = '\0';
		hsph__message(error, error_size, "%s: out of memory", s->path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	s->count++;
	hsph_result r = write_index(s, error, error_size);
	if (r != HSPH_OK) {
		// The file keeps the entries before this one; so does the index in memory.
		s->len = len;
		s->text[len] = '\0';
		s->count--;
	}
	return r;
}

size_t hsph_series_count(const hsph_series *s)
{
	return s != NULL ? s->count : 0;
}
