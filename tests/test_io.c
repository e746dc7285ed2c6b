// Tests of src/io/io_vtk_write.c, src/io/io_vtk_read.c, src/io/io_vtk_xml_write.c, src/io/io_vtk_xml_read.c,
// src/io/io_series.c and src/io/io_csv.c: round trips through the public API, and readers that survive
// truncated, corrupted and hostile files.
#define _POSIX_C_SOURCE 200809L

#include <dirent.h>
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "hemosph/hemosph.h"
#include "hemosph/io.h"
#include "hemosph/mesh.h"
#include "suites.h"

#if defined(__SANITIZE_ADDRESS__)
#define UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define UNDER_ASAN 1
#endif
#endif

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

static char tmp_dir[64];

static void make_tmp_dir(void)
{
	snprintf(tmp_dir, sizeof tmp_dir, "/tmp/hsph_io_XXXXXX");
	ck_assert_msg(mkdtemp(tmp_dir) != NULL, "mkdtemp: %s", strerror(errno));
}

// Remove the temporary directory and everything in it (it holds only plain files).
static void remove_tmp_dir(void)
{
	DIR *d = opendir(tmp_dir);
	if (d == NULL)
		return;
	struct dirent *e;
	char path[512];
	while ((e = readdir(d)) != NULL) {
		if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
			continue;
		snprintf(path, sizeof path, "%s/%s", tmp_dir, e->d_name);
		unlink(path);
	}
	closedir(d);
	rmdir(tmp_dir);
}

static int count_dir_entries(void)
{
	DIR *d = opendir(tmp_dir);
	ck_assert_ptr_nonnull(d);
	int n = 0;
	struct dirent *e;
	while ((e = readdir(d)) != NULL)
		if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0)
			++n;
	closedir(d);
	return n;
}

static void tmp_path(char *buf, size_t size, const char *name)
{
	snprintf(buf, size, "%s/%s", tmp_dir, name);
}

static void write_bytes(const char *path, const void *data, size_t size)
{
	// A new file each time: ext4 flushes a file that is truncated and rewritten (auto_da_alloc),
	// which made the loops below a hundred times slower.
	unlink(path);
	FILE *f = fopen(path, "wb");
	ck_assert_msg(f != NULL, "%s: %s", path, strerror(errno));
	ck_assert_uint_eq(fwrite(data, 1, size, f), size);
	ck_assert_int_eq(fclose(f), 0);
}

static unsigned char *read_all(const char *path, size_t *size)
{
	FILE *f = fopen(path, "rb");
	ck_assert_msg(f != NULL, "%s: %s", path, strerror(errno));
	ck_assert_int_eq(fseek(f, 0, SEEK_END), 0);
	long n = ftell(f);
	ck_assert_int_ge(n, 0);
	rewind(f);
	unsigned char *buf = malloc((size_t)n + 1);
	ck_assert_ptr_nonnull(buf);
	ck_assert_uint_eq(fread(buf, 1, (size_t)n, f), (size_t)n);
	buf[n] = 0;
	fclose(f);
	*size = (size_t)n;
	return buf;
}

// A small world: a 4 x 4 x 4 block, moving, after one step (so density and pressure are set and the
// arrays are re-sorted: ids are then not in index order).
static hsph_world *small_world(size_t cells)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.01f;
	def.rest_density = 1000.0f;
	def.stiffness = 1000.0f;
	def.viscosity = 0.001f;
	def.num_threads = 1;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.1f;
	hsph_world *w = NULL;
	char error[256];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	for (int a = 0; a < 3; ++a) {
		b.min[a] = 0.02f;
		b.max[a] = 0.02f + 0.01f * (float)cells;
	}
	b.velocity[0] = 0.25f;
	b.velocity[2] = -0.125f;
	size_t added = 0;
	ck_assert_int_eq(hsph_world_add_block(w, &b, &added), HSPH_OK);
	ck_assert_uint_eq(added, cells * cells * cells);
	ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	return w;
}

static void assert_parse_error(hsph_result r, const char *error, const char *path, const char *context)
{
	ck_assert_msg(r == HSPH_ERROR_PARSE, "%s: expected HSPH_ERROR_PARSE, got %d (%s)", context, (int)r, error);
	ck_assert_msg(strstr(error, path) != NULL, "%s: message '%s' does not name the file", context, error);
	ck_assert_msg(strstr(error, ": byte ") != NULL, "%s: message '%s' has no byte offset", context, error);
}

static int same_bits(const void *a, const void *b, size_t size)
{
	return size == 0 || memcmp(a, b, size) == 0;
}

// Splice: replace the first `from` in `buf` by `to`, into a new buffer.
static unsigned char *splice(const unsigned char *buf, size_t size, const char *from, const char *to, size_t *out_size)
{
	size_t fl = strlen(from), tl = strlen(to);
	const unsigned char *at = NULL;
	for (size_t i = 0; i + fl <= size; ++i)
		if (memcmp(buf + i, from, fl) == 0) {
			at = buf + i;
			break;
		}
	ck_assert_msg(at != NULL, "'%s' not found in the file", from);
	size_t head = (size_t)(at - buf);
	unsigned char *out = malloc(size - fl + tl + 1);
	ck_assert_ptr_nonnull(out);
	memcpy(out, buf, head);
	memcpy(out + head, to, tl);
	memcpy(out + head + tl, at + fl, size - head - fl);
	*out_size = size - fl + tl;
	return out;
}

// ---------------------------------------------------------------------------------------------
// VTK
// ---------------------------------------------------------------------------------------------

START_TEST(vtk_round_trip_is_bitwise)
{
	make_tmp_dir();
	hsph_world *w = small_world(4);
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "particles.vtk");
	// Twice: the second write replaces the first through rename().
	ck_assert_msg(hsph_vtk_write_particles(w, path, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_msg(hsph_vtk_write_particles(w, path, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_int_eq(count_dir_entries(), 1); // no temporary file left behind

	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(w, &v, sizeof v), HSPH_OK);
	hsph_particle_dump d;
	ck_assert_msg(hsph_vtk_read_particles(path, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.count, v.count);
	double t = hsph_world_time(w);
	ck_assert(t > 0.0);
	ck_assert(same_bits(&d.time, &t, sizeof t));
	size_t fb = v.count * sizeof(float);
	ck_assert(same_bits(d.x, v.x, fb));
	ck_assert(same_bits(d.y, v.y, fb));
	ck_assert(same_bits(d.z, v.z, fb));
	ck_assert(same_bits(d.vx, v.vx, fb));
	ck_assert(same_bits(d.vy, v.vy, fb));
	ck_assert(same_bits(d.vz, v.vz, fb));
	ck_assert(same_bits(d.density, v.density, fb));
	ck_assert(same_bits(d.pressure, v.pressure, fb));
	ck_assert(same_bits(d.id, v.id, v.count * sizeof(uint32_t)));
	// The step moved something: the comparison is not between zeros.
	int nonzero = 0;
	for (size_t i = 0; i < d.count; ++i)
		nonzero |= d.vx[i] != 0.0f && d.density[i] > 0.0f;
	ck_assert(nonzero);

	hsph_particle_dump_free(&d);
	ck_assert_ptr_null(d.x);
	ck_assert_uint_eq(d.count, 0);
	hsph_particle_dump_free(NULL);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(vtk_empty_world)
{
	make_tmp_dir();
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "empty.vtk");
	ck_assert_msg(hsph_vtk_write_particles(w, path, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_particle_dump d;
	ck_assert_msg(hsph_vtk_read_particles(path, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.count, 0);
	ck_assert(d.time == 0.0);
	ck_assert(d.x != NULL && d.vx != NULL && d.density != NULL && d.id != NULL);
	hsph_particle_dump_free(&d);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(vtk_write_errors)
{
	make_tmp_dir();
	hsph_world *w = small_world(2);
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "no/such/dir/p.vtk");
	ck_assert_int_eq(hsph_vtk_write_particles(w, path, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, path) != NULL, "%s", error);
	ck_assert_msg(strstr(error, strerror(ENOENT)) != NULL, "%s", error);
	ck_assert_int_eq(hsph_vtk_write_particles(NULL, path, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_vtk_write_particles(w, NULL, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(vtk_read_errors)
{
	make_tmp_dir();
	char path[256], error[512] = "";
	hsph_particle_dump d;
	tmp_path(path, sizeof path, "missing.vtk");
	ck_assert_int_eq(hsph_vtk_read_particles(path, &d, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, path) != NULL, "%s", error);
	ck_assert_int_eq(hsph_vtk_read_particles(tmp_dir, &d, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, "not a regular file") != NULL, "%s", error);
	ck_assert_int_eq(hsph_vtk_read_particles(path, NULL, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_vtk_read_particles(NULL, &d, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	remove_tmp_dir();
}
END_TEST

// Offsets where a cut leaves a shorter but valid file: the end of a section's data (with or
// without the newline after it), and the end of the POINT_DATA line.
static int is_section_boundary(const unsigned char *buf, size_t size, size_t cut)
{
	static const char *const keys[] = { "\nVERTICES ", "\nPOINT_DATA ", "\nVECTORS ", "\nSCALARS " };
	if (cut + 1 >= size)
		return 1;
	for (size_t k = 0; k < sizeof keys / sizeof keys[0]; ++k) {
		size_t n = strlen(keys[k]);
		if (cut + n <= size + 1 && cut >= 1 && memcmp(buf + cut - 1, keys[k], n) == 0)
			return 1; // cut right after the newline
		if (cut + n <= size && memcmp(buf + cut, keys[k], n) == 0)
			return 1; // cut right before it
	}
	return 0;
}

START_TEST(vtk_truncated_files_fail_cleanly)
{
	make_tmp_dir();
	hsph_world *w = small_world(3);
	char path[256], cut_path[256], error[512];
	tmp_path(path, sizeof path, "full.vtk");
	tmp_path(cut_path, sizeof cut_path, "cut.vtk");
	ck_assert_int_eq(hsph_vtk_write_particles(w, path, error, sizeof error), HSPH_OK);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	int boundaries_ok = 0;
	for (size_t cut = 0; cut < size; ++cut) {
		write_bytes(cut_path, buf, cut);
		hsph_particle_dump d;
		error[0] = '\0';
		hsph_result r = hsph_vtk_read_particles(cut_path, &d, error, sizeof error);
		char context[64];
		snprintf(context, sizeof context, "cut at %zu of %zu", cut, size);
		if (is_section_boundary(buf, size, cut) && r == HSPH_OK) {
			// A prefix that ends between sections is a valid file with fewer arrays.
			ck_assert_uint_eq(d.count, v.count);
			ck_assert(same_bits(d.x, v.x, v.count * sizeof(float)));
			++boundaries_ok;
		} else {
			assert_parse_error(r, error, cut_path, context);
			ck_assert_ptr_null(d.x);
			ck_assert_uint_eq(d.count, 0);
		}
		hsph_particle_dump_free(&d);
	}
	ck_assert_int_ge(boundaries_ok, 6);
	free(buf);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(vtk_corrupted_headers_fail_cleanly)
{
	static const char *const edits[][2] = {
		{ "# vtk DataFile Version", "# vtk DataFole Version" },
		{ "BINARY", "BINARX" },
		{ "BINARY", "ASCII" },
		{ "DATASET POLYDATA", "DATASET STRUCTURED_GRID" },
		{ "DATASET POLYDATA", "DATASET" },
		{ "FIELD FieldData 1", "FIELD FieldData 2" },
		{ "FIELD FieldData 1", "FIELD FieldData -1" },
		{ "TIME 1 1 double", "TIME 1 99999999 double" },
		{ "TIME 1 1 double", "TIME 1 1 quad" },
		{ "POINTS 27 float", "POINTS -27 float" },
		{ "POINTS 27 float", "POINTS 99999999999999999999999 float" },
		{ "POINTS 27 float", "POINTS 18446744073709551615 float" },
		{ "POINTS 27 float", "POINTS 27 flot" },
		{ "POINTS 27 float", "POINTS 27 int" },
		{ "POINTS 27 float", "POINTS 28 float" },
		{ "POINTS 27 float", "POINTS 27.0 float" },
		{ "POINTS 27 float", "POINTS 27" },
		{ "POINTS 27 float", "POINTS 0x1b float" },
		{ "VERTICES 27 54", "VERTICES 27 4294967296000" },
		{ "VERTICES 27 54", "VERTICES 27 55" },
		{ "POINT_DATA 27", "POINT_DATA 26" },
		{ "POINT_DATA 27", "POINT_DATA" },
		{ "VECTORS velocity float", "VECTORS velocity" },
		{ "VECTORS velocity float", "VECTORZ velocity float" },
		{ "SCALARS density float 1", "SCALARS density float 0" },
		{ "SCALARS density float 1", "SCALARS density float 5" },
		{ "SCALARS density float 1", "SCALARS density flt 1" },
		{ "SCALARS density float 1", "SCALARS velocity float 3" }, // a second velocity array
		{ "SCALARS pressure float 1", "SCALARS density float 1" }, // a second density array
		{ "LOOKUP_TABLE default\n", "LOOKUP_TABLE\n" },
		{ "SCALARS id unsigned_int 1", "SCALARS id unsigned_int 1 2 3 4 5 6 7 8 9" },
		{ "POINTS", "POINTS\x01\x02" },
		{ "DATASET POLYDATA\n", "DATASET POLYDATA\nPOINTS 3 float\n" },
	};
	make_tmp_dir();
	hsph_world *w = small_world(3);
	char path[256], bad_path[256], error[512];
	tmp_path(path, sizeof path, "good.vtk");
	tmp_path(bad_path, sizeof bad_path, "bad.vtk");
	ck_assert_int_eq(hsph_vtk_write_particles(w, path, error, sizeof error), HSPH_OK);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	for (size_t e = 0; e < sizeof edits / sizeof edits[0]; ++e) {
		size_t n;
		unsigned char *bad = splice(buf, size, edits[e][0], edits[e][1], &n);
		write_bytes(bad_path, bad, n);
		free(bad);
		hsph_particle_dump d;
		error[0] = '\0';
		char context[160];
		snprintf(context, sizeof context, "'%s' -> '%s'", edits[e][0], edits[e][1]);
		assert_parse_error(hsph_vtk_read_particles(bad_path, &d, error, sizeof error), error, bad_path, context);
		ck_assert_ptr_null(d.x);
	}
	// A header line without end, and one far too long.
	{
		size_t n = size + 4000;
		unsigned char *bad = malloc(n);
		memcpy(bad, buf, 40);
		memset(bad + 40, 'A', 4000);
		memcpy(bad + 4040, buf + 40, size - 40);
		write_bytes(bad_path, bad, n);
		free(bad);
		hsph_particle_dump d;
		assert_parse_error(hsph_vtk_read_particles(bad_path, &d, error, sizeof error), error, bad_path, "long line");
		ck_assert_msg(strstr(error, "longer than") != NULL, "%s", error);
	}
	{
		unsigned char *bad = malloc(size);
		memcpy(bad, buf, size);
		bad[5] = '\0';
		write_bytes(bad_path, bad, size);
		free(bad);
		hsph_particle_dump d;
		assert_parse_error(hsph_vtk_read_particles(bad_path, &d, error, sizeof error), error, bad_path, "NUL");
	}
	free(buf);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

static const char header[] = "# vtk DataFile Version 3.0\ntest\nBINARY\nDATASET POLYDATA\n";

START_TEST(vtk_huge_counts_are_rejected_before_allocating)
{
	static const char *const bodies[] = {
		"POINTS 4000000000 float\n",
		"POINTS 1000000000000000 double\n",
		"POINTS 1 float\n............\nPOINT_DATA 1\nSCALARS density float 4\n",
		"POINTS 1 float\n............\nVERTICES 1 5000000000\n",
		"POINTS 1 float\n............\nPOINT_DATA 1\nLOOKUP_TABLE t 100000000000\n",
		"FIELD FieldData 4294967295\nTIME 1 1 double\n........\n",
		"FIELD FieldData 1\nBIG 1000000 1000000000 double\n",
		"FIELD FieldData 1\nBIG 4294967295 1152921504606846975 double\n",
		"POINTS 1 float\n............\nPOINT_DATA 1\nFIELD f 1\nBIG 3 1152921504606846975 float\n",
	};
	make_tmp_dir();
#ifndef UNDER_ASAN
	// A reader that trusted the counts would try to allocate gigabytes; with this limit such an
	// allocation fails and the result would be HSPH_ERROR_OUT_OF_MEMORY instead of a parse error.
	struct rlimit old, lim;
	ck_assert_int_eq(getrlimit(RLIMIT_AS, &old), 0);
	lim = old;
	lim.rlim_cur = (rlim_t)512 << 20;
	if (old.rlim_max != RLIM_INFINITY && old.rlim_max < lim.rlim_cur)
		lim.rlim_cur = old.rlim_max;
	ck_assert_int_eq(setrlimit(RLIMIT_AS, &lim), 0);
#endif
	char path[256], error[512];
	tmp_path(path, sizeof path, "huge.vtk");
	for (size_t b = 0; b < sizeof bodies / sizeof bodies[0]; ++b) {
		char file[512];
		memset(file, 0, sizeof file);
		snprintf(file, sizeof file, "%s%s", header, bodies[b]);
		write_bytes(path, file, strlen(file) + 12); // a few bytes of "data" (the terminator and zeros)
		hsph_particle_dump d;
		error[0] = '\0';
		assert_parse_error(hsph_vtk_read_particles(path, &d, error, sizeof error), error, path, bodies[b]);
	}
#ifndef UNDER_ASAN
	ck_assert_int_eq(setrlimit(RLIMIT_AS, &old), 0);
#endif
	remove_tmp_dir();
}
END_TEST

// Big-endian encoders for hand-made files.
static size_t put_f32(unsigned char *p, float f)
{
	uint32_t u;
	memcpy(&u, &f, 4);
	p[0] = (unsigned char)(u >> 24);
	p[1] = (unsigned char)(u >> 16);
	p[2] = (unsigned char)(u >> 8);
	p[3] = (unsigned char)u;
	return 4;
}

static size_t put_u32(unsigned char *p, uint32_t u)
{
	float f;
	memcpy(&f, &u, 4);
	return put_f32(p, f);
}

static size_t put_f64(unsigned char *p, double d)
{
	uint64_t u;
	memcpy(&u, &d, 8);
	put_u32(p, (uint32_t)(u >> 32));
	put_u32(p + 4, (uint32_t)u);
	return 8;
}

static size_t put_text(unsigned char *p, const char *s)
{
	size_t n = strlen(s);
	memcpy(p, s, n);
	return n;
}

// A file another writer could have made: VTK 4.2 with METADATA, double points, cells, extra and
// foreign arrays, the known arrays in other types and in a point FIELD, and CELL_DATA.
START_TEST(vtk_reads_other_legacy_files)
{
	make_tmp_dir();
	unsigned char *b = malloc(8192), *p = b;
	p += put_text(p, "# vtk DataFile Version 4.2\nwritten by hand\nBINARY\nDATASET POLYDATA\n");
	p += put_text(p, "FIELD FieldData 2\nCYCLE 1 1 int\n");
	p += put_u32(p, 7);
	p += put_text(p, "\nTIME 1 1 float\n");
	p += put_f32(p, 0.5f);
	p += put_text(p, "\nPOINTS 3 double\n");
	for (int i = 0; i < 9; ++i)
		p += put_f64(p, 0.1 * i);
	p += put_text(p, "\nMETADATA\nINFORMATION 1\nNAME L2_NORM_RANGE LOCATION vtkDataArray\nDATA 2 0 1.5\n\n");
	p += put_text(p, "VERTICES 3 6\n");
	for (uint32_t i = 0; i < 3; ++i) {
		p += put_u32(p, 1);
		p += put_u32(p, i);
	}
	p += put_text(p, "\nLINES 1 3\n");
	p += put_u32(p, 2);
	p += put_u32(p, 0);
	p += put_u32(p, 1);
	p += put_text(p, "\nPOINT_DATA 3\nSCALARS density double\nLOOKUP_TABLE default\n");
	for (int i = 0; i < 3; ++i)
		p += put_f64(p, 1000.0 + i);
	p += put_text(p, "\nSCALARS flags unsigned_char 1\n"); // no LOOKUP_TABLE line: VTK accepts that
	p += put_text(p, "abc");
	p += put_text(p, "\nNORMALS n float\n");
	for (int i = 0; i < 9; ++i)
		p += put_f32(p, 1.0f);
	p += put_text(p, "\nFIELD FieldData 3\npressure 1 3 float\n");
	for (int i = 0; i < 3; ++i)
		p += put_f32(p, 10.0f * (float)i);
	p += put_text(p, "\nMETADATA\nINFORMATION 0\n\n");
	p += put_text(p, "extra 2 3 short\n");
	p += put_text(p, "123456789012");
	p += put_text(p, "\nNULL_ARRAY\n");
	p += put_text(p, "COLOR_SCALARS c 4\n");
	p += put_text(p, "123456789012");
	p += put_text(p, "\nVECTORS velocity float\n");
	for (int i = 0; i < 9; ++i)
		p += put_f32(p, -1.0f * (float)i);
	p += put_text(p, "\nSCALARS id int 1\nLOOKUP_TABLE default\n");
	for (uint32_t i = 0; i < 3; ++i)
		p += put_u32(p, 100 + i);
	p += put_text(p, "\nTENSORS t float\n");
	for (int i = 0; i < 27; ++i)
		p += put_f32(p, 0.0f);
	p += put_text(p, "\nTEXTURE_COORDINATES tc 2 float\n");
	for (int i = 0; i < 6; ++i)
		p += put_f32(p, 0.0f);
	p += put_text(p, "\nCELL_DATA 4\nSCALARS cellval float 1\nLOOKUP_TABLE mytable\n");
	for (int i = 0; i < 4; ++i)
		p += put_f32(p, 3.0f);
	p += put_text(p, "\nLOOKUP_TABLE mytable 2\n");
	p += put_text(p, "rgbargba");
	p += put_text(p, "\nSCALARS bits bit 1\n");
	p += put_text(p, "x\n\n");

	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "foreign.vtk");
	write_bytes(path, b, (size_t)(p - b));
	hsph_particle_dump d;
	ck_assert_msg(hsph_vtk_read_particles(path, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.count, 3);
	ck_assert(d.time == 0.5);
	for (int i = 0; i < 3; ++i) {
		ck_assert(d.x[i] == (float)(0.1 * (3 * i)));
		ck_assert(d.y[i] == (float)(0.1 * (3 * i + 1)));
		ck_assert(d.z[i] == (float)(0.1 * (3 * i + 2)));
		ck_assert(d.density[i] == 1000.0f + (float)i);
		ck_assert(d.pressure[i] == 10.0f * (float)i);
		ck_assert(d.vx[i] == -1.0f * (float)(3 * i));
		ck_assert(d.vz[i] == -1.0f * (float)(3 * i + 2));
		ck_assert_uint_eq(d.id[i], 100 + (unsigned)i);
	}
	hsph_particle_dump_free(&d);

	// VTK 5.1 cells: OFFSETS and CONNECTIVITY arrays. Only points: the other arrays default.
	p = b;
	p += put_text(p, "# vtk DataFile Version 5.1\nv5\nBINARY\nDATASET POLYDATA\nPOINTS 2 float\n");
	for (int i = 0; i < 6; ++i)
		p += put_f32(p, (float)i);
	p += put_text(p, "\nVERTICES 3 2\nOFFSETS vtktypeint64\n");
	for (int i = 0; i < 3; ++i)
		p += put_f64(p, 0.0);
	p += put_text(p, "\nCONNECTIVITY vtktypeint64\n");
	for (int i = 0; i < 2; ++i)
		p += put_f64(p, 0.0);
	p += put_text(p, "\n");
	write_bytes(path, b, (size_t)(p - b));
	ck_assert_msg(hsph_vtk_read_particles(path, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.count, 2);
	ck_assert(d.time == 0.0);
	ck_assert(d.x[1] == 3.0f && d.z[1] == 5.0f);
	for (int i = 0; i < 2; ++i) {
		ck_assert(d.vx[i] == 0.0f && d.vy[i] == 0.0f && d.vz[i] == 0.0f);
		ck_assert(d.density[i] == 0.0f && d.pressure[i] == 0.0f);
		ck_assert_uint_eq(d.id[i], (unsigned)i);
	}
	hsph_particle_dump_free(&d);

	// An id that is not an unsigned 32-bit integer is an error, not a silent wrap.
	p = b;
	p += put_text(p, header);
	p += put_text(p, "POINTS 1 float\n");
	for (int i = 0; i < 3; ++i)
		p += put_f32(p, 0.0f);
	p += put_text(p, "\nPOINT_DATA 1\nSCALARS id int 1\n");
	p += put_u32(p, 0xffffffffu); // -1
	p += put_text(p, "\n");
	write_bytes(path, b, (size_t)(p - b));
	assert_parse_error(hsph_vtk_read_particles(path, &d, error, sizeof error), error, path, "negative id");
	free(b);
	remove_tmp_dir();
}
END_TEST

// Random damage to a real dump must never crash or hang the reader (run this under ASan).
START_TEST(vtk_reader_survives_random_damage)
{
	make_tmp_dir();
	hsph_world *w = small_world(2);
	char path[256], bad_path[256], error[512];
	tmp_path(path, sizeof path, "good.vtk");
	tmp_path(bad_path, sizeof bad_path, "fuzz.vtk");
	ck_assert_int_eq(hsph_vtk_write_particles(w, path, error, sizeof error), HSPH_OK);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	unsigned char *bad = malloc(size + 64);
	uint64_t state = 0x9E3779B97F4A7C15u;
	int ok = 0;
	for (int iter = 0; iter < 20000; ++iter) {
		memcpy(bad, buf, size);
		size_t n = size;
		int edits = 1 + (int)(state % 4);
		for (int e = 0; e < edits; ++e) {
			state = state * 6364136223846793005u + 1442695040888963407u;
			uint64_t r = state >> 16;
			// Mostly the header region (where the structure is), sometimes anywhere.
			size_t at = (r & 3) ? (size_t)((r >> 2) % (n < 200 ? n : 200)) : (size_t)((r >> 2) % n);
			static const char digits[] = "0123456789-\n 9";
			switch ((r >> 40) % 4) {
			case 0: bad[at] = (unsigned char)(r >> 48); break;
			case 1: bad[at] = (unsigned char)digits[(r >> 48) % (sizeof digits - 1)]; break;
			case 2: n = at; break; // truncate
			default: bad[at] ^= (unsigned char)(1u << ((r >> 48) % 8)); break;
			}
			if (n == 0)
				break;
		}
		write_bytes(bad_path, bad, n);
		hsph_particle_dump d;
		hsph_result res = hsph_vtk_read_particles(bad_path, &d, error, sizeof error);
		ck_assert(res == HSPH_OK || res == HSPH_ERROR_PARSE);
		if (res == HSPH_OK) {
			++ok;
			// Whatever was read is consistent: every array has count elements (ASan checks the reads).
			volatile float sum = 0.0f;
			for (size_t i = 0; i < d.count; ++i)
				sum += d.x[i] + d.y[i] + d.z[i] + d.vx[i] + d.vy[i] + d.vz[i] + d.density[i] + d.pressure[i] +
				       (float)d.id[i];
			(void)sum;
		} else {
			ck_assert_ptr_null(d.x);
		}
		hsph_particle_dump_free(&d);
	}
	ck_assert_int_gt(ok, 0); // some edits hit only data bytes
	free(bad);
	free(buf);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST


// ---------------------------------------------------------------------------------------------
// XML VTK (.vtp, .vtu) and series indexes
// ---------------------------------------------------------------------------------------------

static uint64_t le_u64(const unsigned char *p)
{
	uint64_t u = 0;
	for (int i = 7; i >= 0; --i)
		u = u << 8 | p[i];
	return u;
}

static uint32_t le_u32(const unsigned char *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

// The data of the appended array `name` (the first DataArray of that Name after `after`): checks the
// block's UInt64 byte count is `bytes`.
static const unsigned char *xml_array(const unsigned char *buf, size_t size, const char *after, const char *name,
                                      uint64_t bytes)
{
	const char *text = (const char *)buf;
	const char *start = strstr(text, after);
	ck_assert_msg(start != NULL, "'%s' not in the file", after);
	char key[96];
	snprintf(key, sizeof key, "Name=\"%s\"", name);
	const char *tag = strstr(start, key);
	ck_assert_msg(tag != NULL, "no array %s", name);
	const char *off = strstr(tag, "offset=\"");
	ck_assert_ptr_nonnull(off);
	unsigned long long offset = strtoull(off + 8, NULL, 10);
	const char *data = strstr(text, "<AppendedData encoding=\"raw\">");
	ck_assert_ptr_nonnull(data);
	data = strchr(data, '_');
	ck_assert_ptr_nonnull(data);
	size_t at = (size_t)(data + 1 - text) + (size_t)offset;
	ck_assert(at + 8 <= size);
	ck_assert_msg(le_u64(buf + at) == bytes, "array %s: %llu bytes, %llu expected", name,
	              (unsigned long long)le_u64(buf + at), (unsigned long long)bytes);
	ck_assert(at + 8 + bytes <= size);
	return buf + at + 8;
}

START_TEST(vtp_round_trip_is_bitwise)
{
	make_tmp_dir();
	hsph_world *w = small_world(4);
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "particles.vtp");
	ck_assert_msg(hsph_vtp_write_particles(w, path, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_msg(hsph_vtp_write_particles(w, path, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_int_eq(count_dir_entries(), 1);

	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(w, &v, sizeof v), HSPH_OK);
	const double t = hsph_world_time(w);
	ck_assert(t > 0.0);
	// The .vtu of the same particles (vertex cells) reads back the same.
	char vtu[256];
	tmp_path(vtu, sizeof vtu, "particles.vtu");
	ck_assert_msg(hsph_vtu_write_particles(w, vtu, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_int_eq(hsph_vtu_write_particles(w, NULL, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	// Both readers: the XML one directly and through the dispatcher, and the .vtu.
	for (int via = 0; via < 3; ++via) {
		hsph_particle_dump d;
		hsph_result r = via == 1 ? hsph_read_particles(path, &d, error, sizeof error)
		                         : hsph_vtp_read_particles(via == 2 ? vtu : path, &d, error, sizeof error);
		ck_assert_msg(r == HSPH_OK, "%s", error);
		ck_assert_uint_eq(d.count, v.count);
		ck_assert(same_bits(&d.time, &t, sizeof t));
		size_t fb = v.count * sizeof(float);
		ck_assert(same_bits(d.x, v.x, fb) && same_bits(d.y, v.y, fb) && same_bits(d.z, v.z, fb));
		ck_assert(same_bits(d.vx, v.vx, fb) && same_bits(d.vy, v.vy, fb) && same_bits(d.vz, v.vz, fb));
		ck_assert(same_bits(d.density, v.density, fb));
		ck_assert(same_bits(d.pressure, v.pressure, fb));
		ck_assert(same_bits(d.id, v.id, v.count * sizeof(uint32_t)));
		hsph_particle_dump_free(&d);
	}
	// The layout a third-party reader sees: little-endian blocks, phase and one vertex per particle.
	size_t size;
	unsigned char *buf = read_all(path, &size);
	ck_assert_ptr_nonnull(strstr((const char *)buf, "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
	                                                 "header_type=\"UInt64\">"));
	const size_t n = v.count;
	const unsigned char *time = xml_array(buf, size, "<FieldData>", "TimeValue", 8);
	ck_assert(same_bits(&t, time, 8) || le_u64(time) != 0); // the bits on a little-endian host
	const unsigned char *phase = xml_array(buf, size, "<PointData", "phase", n);
	for (size_t i = 0; i < n; ++i)
		ck_assert_uint_eq(phase[i], v.phase[i]);
	const unsigned char *conn = xml_array(buf, size, "<Verts>", "connectivity", 4 * n);
	const unsigned char *offs = xml_array(buf, size, "<Verts>", "offsets", 4 * n);
	for (size_t i = 0; i < n; ++i) {
		ck_assert_uint_eq(le_u32(conn + 4 * i), i);
		ck_assert_uint_eq(le_u32(offs + 4 * i), i + 1);
	}
	const unsigned char *pts = xml_array(buf, size, "<Points>", "Points", 12 * n);
	for (size_t i = 0; i < n; ++i) {
		uint32_t u;
		memcpy(&u, &v.y[i], 4);
		ck_assert_uint_eq(le_u32(pts + 12 * i + 4), u);
	}
	free(buf);
	buf = read_all(vtu, &size);
	ck_assert_ptr_nonnull(strstr((const char *)buf, "<VTKFile type=\"UnstructuredGrid\""));
	char piece[96];
	snprintf(piece, sizeof piece, "<Piece NumberOfPoints=\"%zu\" NumberOfCells=\"%zu\">", n, n);
	ck_assert_ptr_nonnull(strstr((const char *)buf, piece));
	const unsigned char *types = xml_array(buf, size, "<Cells>", "types", n);
	for (size_t i = 0; i < n; ++i)
		ck_assert_uint_eq(types[i], 1); // VTK_VERTEX
	free(buf);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(vtp_empty_world)
{
	make_tmp_dir();
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "empty.vtp");
	ck_assert_msg(hsph_vtp_write_particles(w, path, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_particle_dump d;
	ck_assert_msg(hsph_read_particles(path, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.count, 0);
	ck_assert(d.time == 0.0);
	ck_assert(d.x != NULL && d.vx != NULL && d.density != NULL && d.id != NULL);
	hsph_particle_dump_free(&d);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	ck_assert_ptr_nonnull(strstr((const char *)buf, "NumberOfPoints=\"0\" NumberOfVerts=\"0\""));
	free(buf);
	// The legacy writer's empty file is read back too (POINTS 0 alone).
	tmp_path(path, sizeof path, "empty.vtk");
	ck_assert_msg(hsph_vtk_write_particles(w, path, error, sizeof error) == HSPH_OK, "%s", error);
	buf = read_all(path, &size);
	ck_assert_ptr_null(strstr((const char *)buf, "VERTICES"));
	free(buf);
	ck_assert_msg(hsph_read_particles(path, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.count, 0);
	hsph_particle_dump_free(&d);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(vtp_write_and_read_errors)
{
	make_tmp_dir();
	hsph_world *w = small_world(2);
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "no/such/dir/p.vtp");
	ck_assert_int_eq(hsph_vtp_write_particles(w, path, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, path) != NULL && strstr(error, strerror(ENOENT)) != NULL, "%s", error);
	ck_assert_int_eq(hsph_vtp_write_particles(NULL, path, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_vtp_write_particles(w, NULL, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_mesh_id none = { 0, 0 };
	tmp_path(path, sizeof path, "m.vtu");
	ck_assert_int_eq(hsph_vtu_write_mesh(w, none, path, error, sizeof error), HSPH_ERROR_NOT_FOUND);
	ck_assert_msg(strstr(error, path) != NULL, "%s", error);
	hsph_particle_dump d;
	tmp_path(path, sizeof path, "missing.vtp");
	ck_assert_int_eq(hsph_vtp_read_particles(path, &d, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_int_eq(hsph_read_particles(path, &d, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, path) != NULL, "%s", error);
	ck_assert_int_eq(hsph_vtp_read_particles(tmp_dir, &d, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_int_eq(hsph_read_particles(path, NULL, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

// Each edit of a good header gives a parse error that names the file and a byte offset, and says
// what is not supported where that is the reason.
START_TEST(vtp_corrupted_headers_fail_cleanly)
{
	static const char *const edits[][3] = {
		{ "<VTKFile", "<VTKFoo", "first element" },
		{ "type=\"PolyData\"", "type=\"ImageData\"", "only PolyData (.vtp) or UnstructuredGrid" },
		{ "encoding=\"raw\"", "encoding=\"base64\"", "only raw" },
		{ "header_type=\"UInt64\"", "header_type=\"UInt16\"", "header_type" },
		{ "byte_order=\"LittleEndian\"", "byte_order=\"Middle\"", "byte_order" },
		{ "header_type=\"UInt64\"", "header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\"", "compressed" },
		{ "Name=\"density\" format=\"appended\"", "Name=\"density\" format=\"ascii\"", "only appended" },
		{ "type=\"Float32\" Name=\"density\"", "type=\"Float16\" Name=\"density\"", "unknown type" },
		{ "NumberOfPoints=\"", "NumberOfPoints=\"x", "not a non-negative integer" },
		{ "NumberOfPoints=\"", "NumberOfPoints=\"9", "bytes, but" },
		{ "NumberOfPoints=\"", "NumberOfPoints=\"99999999999999", "too large" },
		{ "offset=\"16\"", "offset=\"99999999\"", "past the end" },
		{ "Name=\"velocity\" NumberOfComponents=\"3\"", "Name=\"velocity\" NumberOfComponents=\"2\"", "components" },
		{ "<Piece", "<Piece NumberOfPoints=\"1\"/><Piece", "second <Piece>" },
		{ "<AppendedData", "<AppendedDota", "text in the XML header" },
		{ "<AppendedData encoding=\"raw\">", "</VTKFile>", "no <AppendedData>" },
		{ "   _", "   x", "start with '_'" },
		{ "<!--", "<!-", "" },
		{ "<Points>", "<Points>text", "text in the XML header" },
	};
	make_tmp_dir();
	hsph_world *w = small_world(2);
	char path[256], bad_path[256], error[512];
	tmp_path(path, sizeof path, "good.vtp");
	tmp_path(bad_path, sizeof bad_path, "bad.vtp");
	ck_assert_int_eq(hsph_vtp_write_particles(w, path, error, sizeof error), HSPH_OK);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	for (size_t k = 0; k < sizeof edits / sizeof edits[0]; ++k) {
		size_t n;
		unsigned char *bad = splice(buf, size, edits[k][0], edits[k][1], &n);
		write_bytes(bad_path, bad, n);
		hsph_particle_dump d;
		error[0] = '\0';
		hsph_result r = hsph_vtp_read_particles(bad_path, &d, error, sizeof error);
		assert_parse_error(r, error, bad_path, edits[k][1]);
		ck_assert_msg(strstr(error, edits[k][2]) != NULL, "edit '%s': message '%s' lacks '%s'", edits[k][1], error,
		              edits[k][2]);
		ck_assert_ptr_null(d.x);
		free(bad);
	}
	free(buf);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

// Every prefix of a file fails cleanly until the data is complete (the closing tags after it are
// not needed to read it); random damage never crashes, hangs or leaks (run this under ASan).
START_TEST(vtp_reader_survives_truncation_and_damage)
{
	make_tmp_dir();
	hsph_world *w = small_world(2);
	char path[256], bad_path[256], error[512];
	tmp_path(path, sizeof path, "good.vtp");
	tmp_path(bad_path, sizeof bad_path, "bad.vtp");
	ck_assert_int_eq(hsph_vtp_write_particles(w, path, error, sizeof error), HSPH_OK);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	const char *tail = "\n  </AppendedData>";
	size_t data_end = 0;
	for (size_t i = size - strlen(tail); i > 0; --i)
		if (memcmp(buf + i, tail, strlen(tail)) == 0) {
			data_end = i;
			break;
		}
	ck_assert(data_end > 0);
	for (size_t cut = 0; cut < size; ++cut) {
		write_bytes(bad_path, buf, cut);
		hsph_particle_dump d;
		hsph_result r = hsph_vtp_read_particles(bad_path, &d, error, sizeof error);
		char context[64];
		snprintf(context, sizeof context, "cut at %zu of %zu", cut, size);
		if (cut >= data_end)
			ck_assert_msg(r == HSPH_OK, "%s: %s", context, error);
		else
			assert_parse_error(r, error, bad_path, context);
		hsph_particle_dump_free(&d);
	}
	unsigned char *bad = malloc(size);
	ck_assert_ptr_nonnull(bad);
	uint64_t state = 0x2545F4914F6CDD1Du;
	int ok = 0;
	for (int iter = 0; iter < 5000; ++iter) {
		memcpy(bad, buf, size);
		size_t n = size;
		for (int e = 0; e < 1 + (int)(state % 3); ++e) {
			state = state * 6364136223846793005u + 1442695040888963407u;
			uint64_t r = state >> 16;
			size_t at = (r & 3) ? (size_t)((r >> 2) % (n < 1400 ? n : 1400)) : (size_t)((r >> 2) % n);
			static const char chars[] = "0123456789\"<>/= _";
			switch ((r >> 40) % 4) {
			case 0: bad[at] = (unsigned char)(r >> 48); break;
			case 1: bad[at] = (unsigned char)chars[(r >> 48) % (sizeof chars - 1)]; break;
			case 2: n = at; break;
			default: bad[at] ^= (unsigned char)(1u << ((r >> 48) % 8)); break;
			}
			if (n == 0)
				break;
		}
		write_bytes(bad_path, bad, n);
		hsph_particle_dump d;
		hsph_result res = hsph_vtp_read_particles(bad_path, &d, error, sizeof error);
		ck_assert(res == HSPH_OK || res == HSPH_ERROR_PARSE);
		if (res == HSPH_OK) {
			++ok;
			volatile float sum = 0.0f;
			for (size_t i = 0; i < d.count; ++i)
				sum += d.x[i] + d.y[i] + d.z[i] + d.vx[i] + d.vy[i] + d.vz[i] + d.density[i] + d.pressure[i] +
				       (float)d.id[i];
			(void)sum;
		} else {
			ck_assert_ptr_null(d.x);
		}
		hsph_particle_dump_free(&d);
	}
	ck_assert_int_gt(ok, 0);
	free(bad);
	free(buf);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(vtu_mesh_layout)
{
	make_tmp_dir();
	hsph_world_def wd;
	hsph_world_def_init(&wd, sizeof wd);
	hsph_world *w = NULL;
	char error[512] = "", path[256];
	ck_assert_int_eq(hsph_world_create(&wd, &w, error, sizeof error), HSPH_OK);
	hsph_box_mesh_params bp = { { 0, 0, 0 }, { 0.04f, 0.02f, 0.02f }, { 2, 1, 1 } };
	hsph_mesh_data md_data;
	ck_assert_int_eq(hsph_mesh_generate_box(&bp, &md_data, error, sizeof error), HSPH_OK);
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.name = "slab";
	md.node_count = md_data.node_count;
	md.nodes = md_data.nodes;
	md.tet_count = md_data.tet_count;
	md.tets = md_data.tets;
	hsph_mesh_id id;
	ck_assert_int_eq(hsph_world_add_mesh(w, &md, &id), HSPH_OK);
	hsph_mesh_data_free(&md_data);
	const float lo[3] = { -1, -1, -1 }, hi[3] = { 1e-6f, 1, 1 };
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 1, NULL), HSPH_OK);
	ck_assert_int_eq(hsph_world_step(w, 0.01), HSPH_OK);
	hsph_mesh_view v;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &v, sizeof v), HSPH_OK);
	char cut[256];
	tmp_path(path, sizeof path, "mesh_slab_000001.vtu");
	ck_assert_msg(hsph_vtu_write_mesh(w, id, path, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_int_eq(count_dir_entries(), 1);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	const size_t n = v.node_count, t = v.tet_count;
	char piece[96];
	snprintf(piece, sizeof piece, "<Piece NumberOfPoints=\"%zu\" NumberOfCells=\"%zu\">", n, t);
	ck_assert_ptr_nonnull(strstr((const char *)buf, piece));
	double time = hsph_world_time(w);
	uint64_t tbits;
	memcpy(&tbits, &time, 8);
	ck_assert(le_u64(xml_array(buf, size, "<FieldData>", "TimeValue", 8)) == tbits);
	const unsigned char *pts = xml_array(buf, size, "<Points>", "Points", 12 * n);
	const unsigned char *disp = xml_array(buf, size, "<PointData", "displacement", 12 * n);
	const unsigned char *vel = xml_array(buf, size, "<PointData", "velocity", 12 * n);
	const unsigned char *fixed = xml_array(buf, size, "<PointData", "fixed", n);
	int moved = 0, fixed_nodes = 0;
	for (size_t k = 0; k < 3 * n; ++k) {
		float d = v.positions[k] - v.rest_positions[k];
		uint32_t a, b, c;
		memcpy(&a, &v.positions[k], 4);
		memcpy(&b, &d, 4);
		memcpy(&c, &v.velocities[k], 4);
		ck_assert_uint_eq(le_u32(pts + 4 * k), a);
		ck_assert_uint_eq(le_u32(disp + 4 * k), b);
		ck_assert_uint_eq(le_u32(vel + 4 * k), c);
		moved |= d != 0.0f;
	}
	for (size_t k = 0; k < n; ++k) {
		ck_assert_uint_eq(fixed[k], v.fixed[k] != 0);
		fixed_nodes += fixed[k];
	}
	ck_assert(moved && fixed_nodes > 0);
	const unsigned char *conn = xml_array(buf, size, "<Cells>", "connectivity", 16 * t);
	const unsigned char *offs = xml_array(buf, size, "<Cells>", "offsets", 4 * t);
	const unsigned char *types = xml_array(buf, size, "<Cells>", "types", t);
	for (size_t c = 0; c < t; ++c) {
		for (int a = 0; a < 4; ++a)
			ck_assert_uint_eq(le_u32(conn + 16 * c + 4 * (size_t)a), v.tets[4 * c + (size_t)a]);
		ck_assert_uint_eq(le_u32(offs + 4 * c), 4 * (c + 1));
		ck_assert_uint_eq(types[c], 10);
	}
	// The particle reader refuses a mesh file with a message that says why.
	hsph_particle_dump d;
	ck_assert_int_eq(hsph_read_particles(path, &d, error, sizeof error), HSPH_ERROR_PARSE);
	ck_assert_msg(strstr(error, "not a particle file") != NULL, "%s", error);
	// The mesh reader gives back the nodes (bit for bit) and the tetrahedra, and the time.
	hsph_mesh_data back;
	double back_time = -1.0;
	ck_assert_msg(hsph_vtu_read_mesh(path, &back, &back_time, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(back.node_count, n);
	ck_assert_uint_eq(back.tet_count, t);
	ck_assert(back_time == time);
	ck_assert(memcmp(back.nodes, v.positions, 12 * n) == 0);
	ck_assert(memcmp(back.tets, v.tets, 16 * t) == 0);
	hsph_mesh_data_free(&back);
	// A cut file, a particle file and a missing one are refused with the file named.
	tmp_path(cut, sizeof cut, "cut.vtu");
	FILE *f = fopen(cut, "wb");
	ck_assert_ptr_nonnull(f);
	ck_assert_uint_eq(fwrite(buf, 1, size - 64, f), size - 64);
	fclose(f);
	ck_assert_int_eq(hsph_vtu_read_mesh(cut, &back, NULL, error, sizeof error), HSPH_ERROR_PARSE);
	ck_assert_msg(strstr(error, "cut.vtu") != NULL, "%s", error);
	ck_assert_ptr_null(back.nodes);
	ck_assert_int_eq(hsph_vtu_read_mesh("/nonexistent/m.vtu", &back, NULL, error, sizeof error), HSPH_ERROR_IO);
	remove(cut);
	free(buf);
	hsph_world_destroy(w);
	remove_tmp_dir();
}
END_TEST

START_TEST(series_indexes)
{
	make_tmp_dir();
	char path[256], error[512] = "";
	hsph_series *s = NULL;
	tmp_path(path, sizeof path, "particles.pvd");
	ck_assert_msg(hsph_series_open(path, &s, error, sizeof error) == HSPH_OK, "%s", error);
	size_t size;
	unsigned char *buf = read_all(path, &size);
	ck_assert_str_eq((const char *)buf, "<?xml version=\"1.0\"?>\n"
	                                    "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
	                                    "  <Collection>\n  </Collection>\n</VTKFile>\n");
	free(buf);
	ck_assert_int_eq(hsph_series_add(s, 0.0, "particles_000000.vtp", error, sizeof error), HSPH_OK);
	ck_assert_int_eq(hsph_series_add(s, 0.1, "a&b<\"c\">.vtp", error, sizeof error), HSPH_OK);
	ck_assert_uint_eq(hsph_series_count(s), 2);
	// Refused entries leave the index as it was.
	ck_assert_int_eq(hsph_series_add(s, 0.0 / 0.0, "x.vtp", error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(error, path) != NULL && strstr(error, "x.vtp") != NULL, "%s", error);
	ck_assert_int_eq(hsph_series_add(s, 1.0, "", error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_series_add(s, 1.0, "a\nb", error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_series_add(NULL, 1.0, "a", error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_uint_eq(hsph_series_count(s), 2);
	buf = read_all(path, &size);
	ck_assert_str_eq((const char *)buf,
	                 "<?xml version=\"1.0\"?>\n"
	                 "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
	                 "  <Collection>\n"
	                 "    <DataSet timestep=\"0\" part=\"0\" file=\"particles_000000.vtp\"/>\n"
	                 "    <DataSet timestep=\"0.10000000000000001\" part=\"0\" file=\"a&amp;b&lt;&quot;c&quot;&gt;.vtp\"/>\n"
	                 "  </Collection>\n</VTKFile>\n");
	free(buf);
	hsph_series_close(s);
	ck_assert_int_eq(count_dir_entries(), 1); // no temporary file left behind

	tmp_path(path, sizeof path, "particles.vtk.series");
	ck_assert_msg(hsph_series_open(path, &s, error, sizeof error) == HSPH_OK, "%s", error);
	buf = read_all(path, &size);
	ck_assert_str_eq((const char *)buf, "{\n  \"file-series-version\" : \"1.0\",\n  \"files\" : [\n  ]\n}\n");
	free(buf);
	ck_assert_int_eq(hsph_series_add(s, 0.0, "p_0.vtk", error, sizeof error), HSPH_OK);
	ck_assert_int_eq(hsph_series_add(s, 2.5e-3, "q\"\\.vtk", error, sizeof error), HSPH_OK);
	buf = read_all(path, &size);
	ck_assert_str_eq((const char *)buf, "{\n  \"file-series-version\" : \"1.0\",\n  \"files\" : [\n"
	                                    "    { \"name\" : \"p_0.vtk\", \"time\" : 0 },\n"
	                                    "    { \"name\" : \"q\\\"\\\\.vtk\", \"time\" : 0.0025000000000000001 }\n"
	                                    "  ]\n}\n");
	free(buf);
	hsph_series_close(s);
	hsph_series_close(NULL);
	ck_assert_uint_eq(hsph_series_count(NULL), 0);

	tmp_path(path, sizeof path, "index.txt");
	ck_assert_int_eq(hsph_series_open(path, &s, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(s);
	ck_assert_msg(strstr(error, path) != NULL && strstr(error, ".pvd") != NULL, "%s", error);
	tmp_path(path, sizeof path, "no/dir/x.pvd");
	ck_assert_int_eq(hsph_series_open(path, &s, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, path) != NULL, "%s", error);
	ck_assert_int_eq(hsph_series_open(NULL, &s, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	remove_tmp_dir();
}
END_TEST

// ---------------------------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------------------------

static const char csv_header[] = "step,time,dt,particles,rho_mean,rho_min,rho_max,v_max,e_kin,wall_ms,"
                                 "e_pot,e_int,mass,dt_limit,neighbours_mean,gradient_scale,wall_clamps,"
                                 "grid_ms,density_ms,forces_ms,integrate_ms,recovered_removed,recovered_clamped,"
                                 "recovered_meshes,density_iterations,density_error_mean,density_error_max,"
                                 "divergence_iterations,divergence_error_mean,divergence_error_max,solver_capped,surface_contacts";

static hsph_step_stats sample_stats(int k)
{
	hsph_step_stats s;
	memset(&s, 0, sizeof s);
	s.step = (uint64_t)k * 1000000007u;
	s.time = 0.1 * k + 1e-17;
	s.dt = 1.0 / 3.0 * 1e-4 * (k + 1);
	s.dt_limit = k % 6;
	s.particles = 4000000000u - (uint32_t)k;
	s.rho_mean = 1000.0f + 0.1f * (float)k;
	s.rho_min = 999.999f;
	s.rho_max = 1.0f / 3.0f;
	s.v_max = 1e-30f;
	s.neighbours_mean = 26.123456f;
	s.wall_clamps = (uint32_t)k;
	s.mass = 0.8 * (k + 1);
	s.e_kin = 1e-300;
	s.e_pot = -123456.789012345;
	s.e_int = 5e-324;
	s.wall_ms = 12.5;
	s.grid_ms = 0.1;
	s.density_ms = 0.2;
	s.forces_ms = 0.3;
	s.integrate_ms = 0.4 * k;
	s.gradient_scale = 1.0f + 1.0f / 7.0f;
	s.recovered_removed = 4000000000u + (uint32_t)k;
	s.recovered_clamped = (uint32_t)(7 * k);
	s.recovered_meshes = (uint32_t)(k % 2);
	s.density_iterations = (uint32_t)(3 + k);
	s.density_error_mean = 4.9e-4f / (float)(k + 1);
	s.density_error_max = 1.0f / 3.0f;
	s.divergence_iterations = 100000u;
	s.divergence_error_mean = 1e-38f;
	s.divergence_error_max = 0.1f * (float)k;
	s.solver_capped = (uint32_t)(k % 16);
	s.surface_contacts = 3000000000u + (uint32_t)k;
	return s;
}

#define FIELD_AS(type, conv, expected)                                                              \
	do {                                                                                              \
		type value_ = (type)conv(tok[f], &end);                                                       \
		type want_ = (expected);                                                                      \
		ck_assert_msg(*end == '\0' && memcmp(&value_, &want_, sizeof value_) == 0,                    \
		              "row %d column %d: '%s'", k, f, tok[f]);                                        \
		++f;                                                                                          \
	} while (0)

static unsigned long long to_ull(const char *s, char **end)
{
	return strtoull(s, end, 10);
}

START_TEST(csv_round_trip)
{
	make_tmp_dir();
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "stats.csv");
	hsph_stats_csv *w = NULL;
	ck_assert_msg(hsph_stats_csv_open(path, &w, error, sizeof error) == HSPH_OK, "%s", error);
	for (int k = 0; k < 3; ++k) {
		hsph_step_stats s = sample_stats(k);
		ck_assert_int_eq(hsph_stats_csv_write(w, &s), HSPH_OK);
	}
	ck_assert_int_eq(hsph_stats_csv_close(w), HSPH_OK);

	size_t size;
	char *text = (char *)read_all(path, &size);
	char *save = NULL, *line = strtok_r(text, "\n", &save);
	ck_assert_ptr_nonnull(line);
	ck_assert_str_eq(line, csv_header);
	int k = 0;
	while ((line = strtok_r(NULL, "\n", &save)) != NULL) {
		char *tok[33];
		int n = 0;
		for (char *c = line;; ++c) {
			tok[n++] = c;
			c = strchr(c, ',');
			if (c == NULL || n == 33)
				break;
			*c = '\0';
		}
		ck_assert_int_eq(n, 32);
		hsph_step_stats s = sample_stats(k);
		char *end;
		int f = 0;
		FIELD_AS(uint64_t, to_ull, s.step);
		FIELD_AS(double, strtod, s.time);
		FIELD_AS(double, strtod, s.dt);
		FIELD_AS(uint32_t, to_ull, s.particles);
		FIELD_AS(float, strtof, s.rho_mean);
		FIELD_AS(float, strtof, s.rho_min);
		FIELD_AS(float, strtof, s.rho_max);
		FIELD_AS(float, strtof, s.v_max);
		FIELD_AS(double, strtod, s.e_kin);
		FIELD_AS(double, strtod, s.wall_ms);
		FIELD_AS(double, strtod, s.e_pot);
		FIELD_AS(double, strtod, s.e_int);
		FIELD_AS(double, strtod, s.mass);
		FIELD_AS(int32_t, to_ull, s.dt_limit);
		FIELD_AS(float, strtof, s.neighbours_mean);
		FIELD_AS(float, strtof, s.gradient_scale);
		FIELD_AS(uint32_t, to_ull, s.wall_clamps);
		FIELD_AS(double, strtod, s.grid_ms);
		FIELD_AS(double, strtod, s.density_ms);
		FIELD_AS(double, strtod, s.forces_ms);
		FIELD_AS(double, strtod, s.integrate_ms);
		FIELD_AS(uint32_t, to_ull, s.recovered_removed);
		FIELD_AS(uint32_t, to_ull, s.recovered_clamped);
		FIELD_AS(uint32_t, to_ull, s.recovered_meshes);
		FIELD_AS(uint32_t, to_ull, s.density_iterations);
		FIELD_AS(float, strtof, s.density_error_mean);
		FIELD_AS(float, strtof, s.density_error_max);
		FIELD_AS(uint32_t, to_ull, s.divergence_iterations);
		FIELD_AS(float, strtof, s.divergence_error_mean);
		FIELD_AS(float, strtof, s.divergence_error_max);
		FIELD_AS(uint32_t, to_ull, s.solver_capped);
		FIELD_AS(uint32_t, to_ull, s.surface_contacts);
		++k;
	}
	ck_assert_int_eq(k, 3);
	free(text);
	remove_tmp_dir();
}
END_TEST

START_TEST(csv_errors)
{
	make_tmp_dir();
	char path[256], error[512] = "";
	tmp_path(path, sizeof path, "no/such/dir/stats.csv");
	hsph_stats_csv *w = (hsph_stats_csv *)&w;
	ck_assert_int_eq(hsph_stats_csv_open(path, &w, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_ptr_null(w);
	ck_assert_msg(strstr(error, path) != NULL && strstr(error, strerror(ENOENT)) != NULL, "%s", error);
	ck_assert_int_eq(hsph_stats_csv_open(NULL, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_stats_csv_close(NULL), HSPH_OK);
	hsph_step_stats s = sample_stats(1);
	ck_assert_int_eq(hsph_stats_csv_write(NULL, &s), HSPH_ERROR_INVALID_ARGUMENT);

	// A full disk: the failure may show in a write or only at close, and close must report it.
	if (access("/dev/full", W_OK) == 0) {
		ck_assert_int_eq(hsph_stats_csv_open("/dev/full", &w, error, sizeof error), HSPH_OK);
		int failed_write = 0;
		for (int i = 0; i < 200; ++i)
			failed_write |= hsph_stats_csv_write(w, &s) != HSPH_OK;
		(void)failed_write;
		ck_assert_int_eq(hsph_stats_csv_close(w), HSPH_ERROR_IO);
	}
	remove_tmp_dir();
}
END_TEST

Suite *io_suite(void)
{
	Suite *s = suite_create("io");
	TCase *vtk = tcase_create("vtk");
	tcase_set_timeout(vtk, 60);
	tcase_add_test(vtk, vtk_round_trip_is_bitwise);
	tcase_add_test(vtk, vtk_empty_world);
	tcase_add_test(vtk, vtk_write_errors);
	tcase_add_test(vtk, vtk_read_errors);
	tcase_add_test(vtk, vtk_truncated_files_fail_cleanly);
	tcase_add_test(vtk, vtk_corrupted_headers_fail_cleanly);
	tcase_add_test(vtk, vtk_huge_counts_are_rejected_before_allocating);
	tcase_add_test(vtk, vtk_reads_other_legacy_files);
	tcase_add_test(vtk, vtk_reader_survives_random_damage);
	suite_add_tcase(s, vtk);
	TCase *xml = tcase_create("xml");
	tcase_set_timeout(xml, 60);
	tcase_add_test(xml, vtp_round_trip_is_bitwise);
	tcase_add_test(xml, vtp_empty_world);
	tcase_add_test(xml, vtp_write_and_read_errors);
	tcase_add_test(xml, vtp_corrupted_headers_fail_cleanly);
	tcase_add_test(xml, vtp_reader_survives_truncation_and_damage);
	tcase_add_test(xml, vtu_mesh_layout);
	tcase_add_test(xml, series_indexes);
	suite_add_tcase(s, xml);
	TCase *csv = tcase_create("csv");
	tcase_set_timeout(csv, 60);
	tcase_add_test(csv, csv_round_trip);
	tcase_add_test(csv, csv_errors);
	suite_add_tcase(s, csv);
	return s;
}
