// Per-step statistics as CSV, the writer of hemosph/io.h. Columns are documented in
// docs/output-formats.md; the first ten are a stable contract, later ones are only ever appended.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/hemosph.h"
#include "base/alloc.h"
#include "hemosph/io.h"
#include "io/io_file.h"
#include "base/message.h"

#define PRINTF_LIKE HSPH_PRINTF_LIKE

struct hsph_stats_csv {
	FILE *f;
	int failed;               // a write failed: close reports HSPH_ERROR_IO
};

static const char header[] = "step,time,dt,particles,rho_mean,rho_min,rho_max,v_max,e_kin,wall_ms,"
                             "e_pot,e_int,mass,dt_limit,neighbours_mean,gradient_scale,wall_clamps,"
                             "grid_ms,density_ms,forces_ms,integrate_ms,recovered_removed,recovered_clamped,"
                             "recovered_meshes,density_iterations,density_error_mean,density_error_max,"
                             "divergence_iterations,divergence_error_mean,divergence_error_max,solver_capped,surface_contacts\n";

hsph_result hsph_stats_csv_open(const char *path, hsph_stats_csv **out_writer, char *error, size_t error_size)
{
	if (out_writer == NULL || path == NULL) {
		if (error && error_size)
			snprintf(error, error_size, "hsph_stats_csv_open: %s is NULL", path ? "out_writer" : "path");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*out_writer = NULL;
	hsph_stats_csv *w = hsph__mem_alloc(sizeof *w);
	if (w == NULL) {
		if (error && error_size)
			snprintf(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	w->failed = 0;
	w->f = fopen(path, "w");
	if (w->f == NULL || fputs(header, w->f) == EOF) {
		if (error && error_size)
			snprintf(error, error_size, "%s: cannot write: %s", path, strerror(errno));
		if (w->f)
			fclose(w->f);
		hsph__mem_free(w);
		return HSPH_ERROR_IO;
	}
	*out_writer = w;
	return HSPH_OK;
}

// One row under construction.
typedef struct row_buf {
	char text[1024];
	size_t len;
	int overflow;
} row_buf;

// Append one formatted number and its separator. printf follows LC_NUMERIC, and a host that set
// a locale with a decimal comma would get rows with too many columns: the C decimal point is put
// back, number by number (the separators are commas too, so not on the whole row).
static void PRINTF_LIKE(3, 4) field(row_buf *b, char sep, const char *fmt, ...)
{
	char num[64];
	va_list ap;
	va_start(ap, fmt);
	int n = vsnprintf(num, sizeof num, fmt, ap);
	va_end(ap);
	if (n < 0 || (size_t)n >= sizeof num) {
		b->overflow = 1;
		return;
	}
	hsph__io_c_decimal_point(num);
	size_t len = strlen(num);
	if (b->len + len + 2 > sizeof b->text) {
		b->overflow = 1;
		return;
	}
	memcpy(b->text + b->len, num, len);
	b->len += len;
	b->text[b->len++] = sep;
	b->text[b->len] = '\0';
}

hsph_result hsph_stats_csv_write(hsph_stats_csv *w, const hsph_step_stats *st)
{
	if (w == NULL || st == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (w->failed)
		return HSPH_ERROR_IO;
	// %.17g (doubles) and %.9g (floats) are the shortest fixed precisions that always read back to
	// the same bits.
	row_buf b;
	b.len = 0;
	b.overflow = 0;
	field(&b, ',', "%" PRIu64, st->step);
	field(&b, ',', "%.17g", st->time);
	field(&b, ',', "%.17g", st->dt);
	field(&b, ',', "%" PRIu32, st->particles);
	field(&b, ',', "%.9g", (double)st->rho_mean);
	field(&b, ',', "%.9g", (double)st->rho_min);
	field(&b, ',', "%.9g", (double)st->rho_max);
	field(&b, ',', "%.9g", (double)st->v_max);
	field(&b, ',', "%.17g", st->e_kin);
	field(&b, ',', "%.17g", st->wall_ms);
	field(&b, ',', "%.17g", st->e_pot);
	field(&b, ',', "%.17g", st->e_int);
	field(&b, ',', "%.17g", st->mass);
	field(&b, ',', "%d", (int)st->dt_limit);
	field(&b, ',', "%.9g", (double)st->neighbours_mean);
	field(&b, ',', "%.9g", (double)st->gradient_scale);
	field(&b, ',', "%" PRIu32, st->wall_clamps);
	field(&b, ',', "%.17g", st->grid_ms);
	field(&b, ',', "%.17g", st->density_ms);
	field(&b, ',', "%.17g", st->forces_ms);
	field(&b, ',', "%.17g", st->integrate_ms);
	field(&b, ',', "%" PRIu32, st->recovered_removed);
	field(&b, ',', "%" PRIu32, st->recovered_clamped);
	field(&b, ',', "%" PRIu32, st->recovered_meshes);
	field(&b, ',', "%" PRIu32, st->density_iterations);
	field(&b, ',', "%.9g", (double)st->density_error_mean);
	field(&b, ',', "%.9g", (double)st->density_error_max);
	field(&b, ',', "%" PRIu32, st->divergence_iterations);
	field(&b, ',', "%.9g", (double)st->divergence_error_mean);
	field(&b, ',', "%.9g", (double)st->divergence_error_max);
	field(&b, ',', "%" PRIu32, st->solver_capped);
	field(&b, '\n', "%" PRIu32, st->surface_contacts);
	if (b.overflow || fwrite(b.text, 1, b.len, w->f) != b.len) {
		w->failed = 1;
		return HSPH_ERROR_IO;
	}
	return HSPH_OK;
}

hsph_result hsph_stats_csv_close(hsph_stats_csv *w)
{
	if (w == NULL)
		return HSPH_OK;
	int bad = w->failed;
	if (fflush(w->f) != 0 || ferror(w->f))
		bad = 1;
	if (fclose(w->f) != 0)
		bad = 1;
	hsph__mem_free(w);
	return bad ? HSPH_ERROR_IO : HSPH_OK;
}
