// Particle dumps as XML VTK PolyData (.vtp): the reader hsph_vtp_read_particles() of hemosph/io.h, and
// hsph_read_particles(), which picks this reader or the legacy one (io_vtk_read.c) by the first bytes.
//
// A format module: public headers only. It reads what io_vtk_xml_write.c writes and the same layout
// from other writers (ParaView saves with "raw" appended data when asked for no encoding): arrays all
// in one appended block of raw binary, either byte order, UInt32 or UInt64 block headers. Base64,
// inline arrays and compressed files are refused with a message that says so, not misread.
//
// Like the legacy reader it is meant to survive hostile input: the file is read whole (its size,
// taken once, bounds every allocation), the XML header is scanned with bounded loops that always
// advance, and every array's offset and byte count are checked against the file before they are used.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "hemosph/io.h"
#include "base/alloc.h"
#include "io/io_file.h"
#include "base/message.h"

#define PRINTF_LIKE HSPH_PRINTF_LIKE
#define MAX_ATTRS 24
#define MAX_ARRAYS 64

typedef struct xml_in {
	const char *path;
	char *error;
	size_t error_size;
	const unsigned char *data;
	size_t size;
	size_t pos;
} xml_in;

static hsph_result PRINTF_LIKE(3, 4) fail_at(xml_in *in, size_t offset, const char *fmt, ...)
{
	char what[512];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(what, sizeof what, fmt, ap);
	va_end(ap);
	hsph__message(in->error, in->error_size, "%s: byte %zu: %s", in->path, offset, what);
	return HSPH_ERROR_PARSE;
}

// A text slice of the file (attribute names and values are not NUL-terminated in place).
typedef struct slice {
	const char *p;
	size_t n;
} slice;

static int slice_is(slice s, const char *text)
{
	return s.p != NULL && strlen(text) == s.n && memcmp(s.p, text, s.n) == 0;
}

typedef struct xml_tag {
	size_t at;                // offset of '<'
	int closing;              // </name>
	int empty;                // <name ... />
	slice name;
	slice attr_name[MAX_ATTRS], attr_value[MAX_ATTRS];
	int attrs;
} xml_tag;

static slice attr(const xml_tag *t, const char *name)
{
	for (int k = 0; k < t->attrs; ++k)
		if (slice_is(t->attr_name[k], name))
			return t->attr_value[k];
	slice none = { NULL, 0 };
	return none;
}

static int is_space(unsigned char c)
{
	return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

static int is_name_char(unsigned char c)
{
	return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == ':' ||
	       c == '-' || c == '.';
}

// Skip blanks; anything else before the next '<' is text content, which the header of a file whose
// arrays are all appended does not have.
static hsph_result skip_to_tag(xml_in *in)
{
	while (in->pos < in->size && is_space(in->data[in->pos]))
		++in->pos;
	if (in->pos >= in->size)
		return fail_at(in, in->pos, "unexpected end of file in the XML header (no <AppendedData>)");
	if (in->data[in->pos] != '<')
		return fail_at(in, in->pos, "text in the XML header: only arrays with format=\"appended\" are supported "
		                            "(not inline ascii or binary ones)");
	return HSPH_OK;
}

// Skip from in->pos past `end` (a comment's "-->", a declaration's "?>").
static hsph_result skip_past(xml_in *in, const char *end, const char *what)
{
	size_t start = in->pos, m = strlen(end);
	for (; in->pos + m <= in->size; ++in->pos)
		if (memcmp(in->data + in->pos, end, m) == 0) {
			in->pos += m;
			return HSPH_OK;
		}
	return fail_at(in, start, "unterminated %s", what);
}

// The next element tag (comments and <?...?> are skipped).
static hsph_result next_tag(xml_in *in, xml_tag *t)
{
	hsph_result r;
	for (;;) {
		if ((r = skip_to_tag(in)) != HSPH_OK)
			return r;
		if (in->size - in->pos >= 4 && memcmp(in->data + in->pos, "<!--", 4) == 0) {
			if ((r = skip_past(in, "-->", "comment")) != HSPH_OK)
				return r;
		} else if (in->size - in->pos >= 2 && memcmp(in->data + in->pos, "<?", 2) == 0) {
			if ((r = skip_past(in, "?>", "XML declaration")) != HSPH_OK)
				return r;
		} else if (in->size - in->pos >= 2 && in->data[in->pos + 1] == '!') {
			return fail_at(in, in->pos, "DOCTYPE or CDATA is not supported in a VTK file");
		} else {
			break;
		}
	}
	memset(t, 0, sizeof *t);
	t->at = in->pos++;
	if (in->pos < in->size && in->data[in->pos] == '/') {
		t->closing = 1;
		++in->pos;
	}
	size_t s = in->pos;
	while (in->pos < in->size && is_name_char(in->data[in->pos]))
		++in->pos;
	if (in->pos == s)
		return fail_at(in, t->at, "'<' not followed by an element name");
	t->name.p = (const char *)in->data + s;
	t->name.n = in->pos - s;
	for (;;) {
		while (in->pos < in->size && is_space(in->data[in->pos]))
			++in->pos;
		if (in->pos >= in->size)
			return fail_at(in, t->at, "unterminated tag <%.*s", (int)(t->name.n < 40 ? t->name.n : 40), t->name.p);
		unsigned char c = in->data[in->pos];
		if (c == '>') {
			++in->pos;
			return HSPH_OK;
		}
		if (c == '/' && in->pos + 1 < in->size && in->data[in->pos + 1] == '>' && !t->closing) {
			in->pos += 2;
			t->empty = 1;
			return HSPH_OK;
		}
		if (t->closing)
			return fail_at(in, in->pos, "attributes in a closing tag");
		size_t ns = in->pos;
		while (in->pos < in->size && is_name_char(in->data[in->pos]))
			++in->pos;
		if (in->pos == ns)
			return fail_at(in, in->pos, "unexpected character '%c' in tag <%.*s", c >= 0x20 && c < 0x7f ? c : '?',
			               (int)(t->name.n < 40 ? t->name.n : 40), t->name.p);
		size_t ne = in->pos;
		while (in->pos < in->size && is_space(in->data[in->pos]))
			++in->pos;
		if (in->pos >= in->size || in->data[in->pos] != '=')
			return fail_at(in, in->pos, "attribute without '=' in tag <%.*s", (int)(t->name.n < 40 ? t->name.n : 40),
			               t->name.p);
		++in->pos;
		while (in->pos < in->size && is_space(in->data[in->pos]))
			++in->pos;
		if (in->pos >= in->size || (in->data[in->pos] != '"' && in->data[in->pos] != '\''))
			return fail_at(in, in->pos, "attribute value not in quotes");
		unsigned char q = in->data[in->pos++];
		size_t vs = in->pos;
		while (in->pos < in->size && in->data[in->pos] != q)
			++in->pos;
		if (in->pos >= in->size)
			return fail_at(in, vs, "unterminated attribute value");
		if (t->attrs == MAX_ATTRS)
			return fail_at(in, ns, "more than %d attributes in one tag", MAX_ATTRS);
		t->attr_name[t->attrs].p = (const char *)in->data + ns;
		t->attr_name[t->attrs].n = ne - ns;
		t->attr_value[t->attrs].p = (const char *)in->data + vs;
		t->attr_value[t->attrs].n = in->pos - vs;
		t->attrs++;
		++in->pos;
	}
}

// A non-negative decimal integer attribute, at most `max`.
static hsph_result parse_count(xml_in *in, const xml_tag *t, const char *name, uint64_t max, int required,
                               uint64_t dflt, uint64_t *out)
{
	slice v = attr(t, name);
	*out = dflt;
	if (v.p == NULL) {
		if (required)
			return fail_at(in, t->at, "<%.*s> has no %s", (int)(t->name.n < 40 ? t->name.n : 40), t->name.p, name);
		return HSPH_OK;
	}
	uint64_t x = 0;
	if (v.n == 0)
		return fail_at(in, t->at, "%s=\"\" is not a non-negative integer", name);
	for (size_t k = 0; k < v.n; ++k) {
		char c = v.p[k];
		if (c < '0' || c > '9')
			return fail_at(in, t->at, "%s=\"%.*s\" is not a non-negative integer", name, (int)(v.n < 40 ? v.n : 40), v.p);
		unsigned d = (unsigned)(c - '0');
		if (x > (max - d) / 10)
			return fail_at(in, t->at, "%s=\"%.*s\" is too large (at most %llu)", name, (int)(v.n < 40 ? v.n : 40), v.p,
			               (unsigned long long)max);
		x = x * 10 + d;
	}
	*out = x;
	return HSPH_OK;
}

typedef enum value_kind { KIND_FLOAT, KIND_SIGNED, KIND_UNSIGNED } value_kind;

typedef struct xml_type {
	const char *name;
	unsigned size;
	value_kind kind;
} xml_type;

static const xml_type xml_types[] = {
	{ "Float32", 4, KIND_FLOAT },  { "Float64", 8, KIND_FLOAT }, { "Int8", 1, KIND_SIGNED },
	{ "UInt8", 1, KIND_UNSIGNED }, { "Int16", 2, KIND_SIGNED },  { "UInt16", 2, KIND_UNSIGNED },
	{ "Int32", 4, KIND_SIGNED },   { "UInt32", 4, KIND_UNSIGNED }, { "Int64", 8, KIND_SIGNED },
	{ "UInt64", 8, KIND_UNSIGNED },
};

typedef enum section { SEC_NONE, SEC_FIELD, SEC_POINT_DATA, SEC_POINTS, SEC_CELLS, SEC_OTHER } section;

typedef struct array_ref {
	section sec;
	slice name;
	const xml_type *type;
	uint64_t ncomp;
	uint64_t offset;          // in the appended data, after the '_'
	size_t at;                // the DataArray tag, for messages
} array_ref;

typedef struct header {
	int unstructured;         // an UnstructuredGrid: particles are its VTK_VERTEX cells
	int big_endian;
	unsigned header_size;     // 4 (UInt32) or 8 (UInt64)
	int have_piece;
	uint64_t count;           // NumberOfPoints
	uint64_t cells;           // NumberOfCells (an UnstructuredGrid's)
	array_ref arrays[MAX_ARRAYS];
	int narrays;
	size_t data_start;        // offset of the first byte after the '_'
} header;

static uint64_t get_uint(const unsigned char *p, unsigned size, int big)
{
	uint64_t u = 0;
	for (unsigned i = 0; i < size; ++i)
		u = u << 8 | p[big ? i : size - 1 - i];
	return u;
}

static double decode(const xml_type *t, const unsigned char *p, int big)
{
	return hsph__io_decode_value(get_uint(p, t->size, big), t->size, t->kind == KIND_FLOAT, t->kind == KIND_SIGNED);
}

static hsph_result read_header(xml_in *in, header *h)
{
	xml_tag t;
	hsph_result r;
	if ((r = next_tag(in, &t)) != HSPH_OK)
		return r;
	if (t.closing || !slice_is(t.name, "VTKFile"))
		return fail_at(in, t.at, "not a VTK XML file (the first element must be <VTKFile>)");
	slice type = attr(&t, "type");
	// An UnstructuredGrid is read for its points (hsph_vtu_write_particles()); its cells are skipped.
	h->unstructured = slice_is(type, "UnstructuredGrid");
	if (!slice_is(type, "PolyData") && !h->unstructured)
		return fail_at(in, t.at, "VTKFile type=\"%.*s\" is not supported; only PolyData (.vtp) or UnstructuredGrid (.vtu)",
		               (int)(type.n < 40 ? type.n : 40), type.p ? type.p : "");
	slice order = attr(&t, "byte_order"), htype = attr(&t, "header_type");
	if (attr(&t, "compressor").p != NULL)
		return fail_at(in, t.at, "compressed files (compressor=\"%.*s\") are not supported",
		               (int)(attr(&t, "compressor").n < 40 ? attr(&t, "compressor").n : 40), attr(&t, "compressor").p);
	if (slice_is(order, "BigEndian"))
		h->big_endian = 1;
	else if (order.p != NULL && !slice_is(order, "LittleEndian"))
		return fail_at(in, t.at, "byte_order=\"%.*s\" is neither LittleEndian nor BigEndian", (int)(order.n < 40 ? order.n : 40),
		               order.p);
	h->header_size = 4;
	if (slice_is(htype, "UInt64"))
		h->header_size = 8;
	else if (htype.p != NULL && !slice_is(htype, "UInt32"))
		return fail_at(in, t.at, "header_type=\"%.*s\" is neither UInt32 nor UInt64", (int)(htype.n < 40 ? htype.n : 40),
		               htype.p);
	if (t.empty)
		return fail_at(in, t.at, "empty <VTKFile/>");

	section sec = SEC_NONE;
	int depth_other = 0; // elements inside a DataArray (InformationKey) or unknown ones are skipped
	for (;;) {
		if ((r = next_tag(in, &t)) != HSPH_OK)
			return r;
		if (slice_is(t.name, "AppendedData") && !t.closing) {
			slice enc = attr(&t, "encoding");
			if (!slice_is(enc, "raw"))
				return fail_at(in, t.at, "AppendedData encoding=\"%.*s\" is not supported; only raw",
				               (int)(enc.n < 40 ? enc.n : 40), enc.p ? enc.p : "");
			while (in->pos < in->size && is_space(in->data[in->pos]))
				++in->pos;
			if (in->pos >= in->size || in->data[in->pos] != '_')
				return fail_at(in, in->pos, "the appended data does not start with '_'");
			h->data_start = in->pos + 1;
			break;
		}
		if (slice_is(t.name, "VTKFile") && t.closing)
			return fail_at(in, t.at, "no <AppendedData>: only files whose arrays are appended raw are supported");
		if (depth_other > 0) {
			if (!t.empty)
				depth_other += t.closing ? -1 : 1;
			continue;
		}
		if (slice_is(t.name, "Piece") && !t.closing) {
			if (h->have_piece)
				return fail_at(in, t.at, "a second <Piece>: only one piece is supported");
			h->have_piece = 1;
			// Counts above 2^32 could not be held by the dump's uint32 ids.
			if ((r = parse_count(in, &t, "NumberOfPoints", UINT32_MAX, 1, 0, &h->count)) != HSPH_OK ||
			    (r = parse_count(in, &t, "NumberOfCells", UINT32_MAX, 0, 0, &h->cells)) != HSPH_OK)
				return r;
			continue;
		}
		static const struct {
			const char *name;
			section sec;
		} sections[] = {
			{ "FieldData", SEC_FIELD }, { "PointData", SEC_POINT_DATA }, { "Points", SEC_POINTS },
			{ "CellData", SEC_OTHER },  { "Verts", SEC_OTHER },          { "Lines", SEC_OTHER },
			{ "Strips", SEC_OTHER },    { "Polys", SEC_OTHER },          { "Cells", SEC_CELLS },
		};
		int known = 0;
		for (size_t k = 0; k < sizeof sections / sizeof sections[0]; ++k)
			if (slice_is(t.name, sections[k].name)) {
				known = 1;
				if (!t.empty)
					sec = t.closing ? SEC_NONE : sections[k].sec;
			}
		if (known || slice_is(t.name, "PolyData") || slice_is(t.name, "UnstructuredGrid") || slice_is(t.name, "Piece"))
			continue;
		if (!slice_is(t.name, "DataArray")) {
			if (!t.empty && !t.closing)
				depth_other = 1;
			continue;
		}
		if (t.closing)
			continue;
		if (sec == SEC_NONE)
			return fail_at(in, t.at, "<DataArray> outside PointData, Points, FieldData or a cell section");
		if (sec == SEC_CELLS && !h->unstructured)
			sec = SEC_OTHER; // <Cells> belongs to an UnstructuredGrid
		slice name = attr(&t, "Name"), tname = attr(&t, "type"), format = attr(&t, "format");
		if (name.p == NULL)
			name.p = "", name.n = 0; // messages print it
		int nn = (int)(name.n < 40 ? name.n : 40);
		if (!slice_is(format, "appended"))
			return fail_at(in, t.at, "array '%.*s': format=\"%.*s\" is not supported; only appended", nn,
			               name.p ? name.p : "", (int)(format.n < 20 ? format.n : 20), format.p ? format.p : "");
		if (h->narrays == MAX_ARRAYS)
			return fail_at(in, t.at, "more than %d arrays", MAX_ARRAYS);
		array_ref *a = &h->arrays[h->narrays];
		memset(a, 0, sizeof *a);
		a->sec = sec;
		a->name = name;
		a->at = t.at;
		for (size_t k = 0; k < sizeof xml_types / sizeof xml_types[0]; ++k)
			if (slice_is(tname, xml_types[k].name))
				a->type = &xml_types[k];
		if (a->type == NULL)
			return fail_at(in, t.at, "array '%.*s': unknown type \"%.*s\"", nn, name.p ? name.p : "",
			               (int)(tname.n < 20 ? tname.n : 20), tname.p ? tname.p : "");
		if ((r = parse_count(in, &t, "NumberOfComponents", 1024, 0, 1, &a->ncomp)) != HSPH_OK ||
		    (r = parse_count(in, &t, "offset", UINT64_MAX, 1, 0, &a->offset)) != HSPH_OK)
			return r;
		if (a->ncomp == 0)
			return fail_at(in, t.at, "array '%.*s': NumberOfComponents=\"0\"", nn, name.p ? name.p : "");
		h->narrays++;
		if (!t.empty)
			depth_other = 1; // up to </DataArray>: an appended array has no content, only Information
	}
	if (!h->have_piece)
		return fail_at(in, in->pos, "no <Piece> in the dataset");
	return HSPH_OK;
}

// The block of one array lies inside the file; returns its declared byte count.
static hsph_result block_bytes(xml_in *in, const header *h, const array_ref *a, uint64_t *bytes)
{
	int nn = (int)(a->name.n < 40 ? a->name.n : 40);
	uint64_t left = in->size - h->data_start;
	if (a->offset > left || left - a->offset < h->header_size)
		return fail_at(in, a->at, "array '%.*s': offset %llu is past the end of the appended data (%llu bytes)", nn,
		               a->name.p, (unsigned long long)a->offset, (unsigned long long)left);
	*bytes = get_uint(in->data + h->data_start + a->offset, h->header_size, h->big_endian);
	if (*bytes > left - a->offset - h->header_size)
		return fail_at(in, h->data_start + (size_t)a->offset, "array '%.*s' declares %llu bytes but only %llu remain in the file",
		               nn, a->name.p, (unsigned long long)*bytes,
		               (unsigned long long)(left - a->offset - h->header_size));
	return HSPH_OK;
}

static hsph_result check_block(xml_in *in, const header *h, const array_ref *a)
{
	uint64_t bytes = 0;
	return block_bytes(in, h, a, &bytes);
}

// The bytes of one array in the appended data: its block header is checked against the file and
// against the size its tuples need.
static hsph_result array_data(xml_in *in, const header *h, const array_ref *a, uint64_t tuples,
                              const unsigned char **out)
{
	int nn = (int)(a->name.n < 40 ? a->name.n : 40);
	uint64_t bytes = 0;
	hsph_result r = block_bytes(in, h, a, &bytes);
	if (r != HSPH_OK)
		return r;
	const unsigned char *p = in->data + h->data_start + a->offset;
	size_t at = h->data_start + (size_t)a->offset;
	// tuples <= 2^32 and ncomp <= 1024, size <= 8: no overflow.
	uint64_t need = tuples * a->ncomp * a->type->size;
	if (bytes != need)
		return fail_at(in, at, "array '%.*s' has %llu bytes, but %llu tuples of %llu x %s need %llu", nn, a->name.p,
		               (unsigned long long)bytes, (unsigned long long)tuples, (unsigned long long)a->ncomp,
		               a->type->name, (unsigned long long)need);
	*out = p + h->header_size;
	return HSPH_OK;
}

// Allocate one array of the dump; one element for an empty dump, so that every pointer is valid.
static void *alloc_array(uint64_t count, size_t size)
{
	return hsph__mem_calloc(count ? (size_t)count : 1, size);
}

static hsph_result decode_floats(xml_in *in, const header *h, const array_ref *a, uint64_t tuples, float *dst[3])
{
	const unsigned char *p;
	hsph_result r = array_data(in, h, a, tuples, &p);
	if (r != HSPH_OK)
		return r;
	for (uint64_t i = 0; i < tuples; ++i)
		for (uint64_t c = 0; c < a->ncomp; ++c, p += a->type->size)
			if (c < 3 && dst[c] != NULL) {
				if (a->type->kind == KIND_FLOAT && a->type->size == 4) {
					uint32_t w = (uint32_t)get_uint(p, 4, h->big_endian);
					memcpy(&dst[c][i], &w, 4); // exact bits, NaN payloads included
				} else {
					dst[c][i] = (float)decode(a->type, p, h->big_endian);
				}
			}
	return HSPH_OK;
}

static hsph_result read_arrays(xml_in *in, const header *h, hsph_particle_dump *d)
{
	const uint64_t n = h->count;
	int have_points = 0;
	for (int k = 0; k < h->narrays; ++k) {
		const array_ref *a = &h->arrays[k];
		int nn = (int)(a->name.n < 40 ? a->name.n : 40);
		hsph_result r = HSPH_OK;
		float **slots[3] = { NULL, NULL, NULL };
		uint64_t want_ncomp = 1;
		if (a->sec == SEC_POINTS) {
			if (have_points)
				return fail_at(in, a->at, "a second array in <Points>");
			if (a->type->kind != KIND_FLOAT)
				return fail_at(in, a->at, "points of type %s: Float32 or Float64 expected", a->type->name);
			have_points = 1;
			slots[0] = &d->x, slots[1] = &d->y, slots[2] = &d->z;
			want_ncomp = 3;
		} else if (a->sec == SEC_FIELD && slice_is(a->name, "TimeValue")) {
			// Field arrays carry their own tuple count; the time is the first value.
			const unsigned char *p;
			uint64_t bytes = 0;
			if ((r = block_bytes(in, h, a, &bytes)) != HSPH_OK)
				return r;
			if (bytes < a->type->size || a->type->kind != KIND_FLOAT)
				return fail_at(in, a->at, "array 'TimeValue' must hold a Float32 or Float64 value");
			if ((r = array_data(in, h, a, bytes / (a->type->size * a->ncomp), &p)) != HSPH_OK)
				return r;
			d->time = decode(a->type, p, h->big_endian);
			continue;
		} else if (a->sec == SEC_POINT_DATA && slice_is(a->name, "velocity")) {
			slots[0] = &d->vx, slots[1] = &d->vy, slots[2] = &d->vz;
			want_ncomp = 3;
		} else if (a->sec == SEC_POINT_DATA && slice_is(a->name, "density")) {
			slots[0] = &d->density;
		} else if (a->sec == SEC_POINT_DATA && slice_is(a->name, "pressure")) {
			slots[0] = &d->pressure;
		} else if (a->sec == SEC_POINT_DATA && slice_is(a->name, "id")) {
			if (d->id != NULL)
				return fail_at(in, a->at, "second point array 'id'");
			if (a->ncomp != 1 || a->type->kind == KIND_FLOAT)
				return fail_at(in, a->at, "array 'id': one integer component expected");
			const unsigned char *p;
			if ((r = array_data(in, h, a, n, &p)) != HSPH_OK)
				return r;
			if ((d->id = alloc_array(n, sizeof *d->id)) == NULL)
				goto oom;
			for (uint64_t i = 0; i < n; ++i, p += a->type->size) {
				double v = decode(a->type, p, h->big_endian);
				if (!(v >= 0.0 && v <= 4294967295.0))
					return fail_at(in, (size_t)(p - in->data), "array 'id': value %g is not an unsigned 32-bit integer", v);
				d->id[i] = (uint32_t)v;
			}
			continue;
		} else if (a->sec == SEC_CELLS && h->unstructured && slice_is(a->name, "types")) {
			// A tissue mesh (tetrahedra) is an UnstructuredGrid too: refused, not read as particles.
			uint64_t bytes = 0;
			if ((r = block_bytes(in, h, a, &bytes)) != HSPH_OK)
				return r;
			const unsigned char *p = in->data + h->data_start + a->offset + h->header_size;
			if (a->type->kind == KIND_FLOAT)
				return fail_at(in, a->at, "cell types of type %s", a->type->name);
			for (uint64_t i = 0; i < bytes / a->type->size; ++i, p += a->type->size) {
				double v = decode(a->type, p, h->big_endian);
				if (v != 1.0)
					return fail_at(in, (size_t)(p - in->data), "cell type %g: not a particle file (a mesh?); particles "
					               "are VTK_VERTEX cells (type 1)", v);
			}
			continue;
		} else {
			// phase, cell arrays, other field data: not part of a dump, but a block that runs past the
			// end of the file still means a cut file.
			if ((r = check_block(in, h, a)) != HSPH_OK)
				return r;
			continue;
		}
		if (a->ncomp != want_ncomp)
			return fail_at(in, a->at, "array '%.*s' has %llu components, %llu expected", nn, a->name.p,
			               (unsigned long long)a->ncomp, (unsigned long long)want_ncomp);
		if (*slots[0] != NULL)
			return fail_at(in, a->at, "second point array '%.*s'", nn, a->name.p);
		float *dst[3] = { NULL, NULL, NULL };
		for (uint64_t c = 0; c < want_ncomp; ++c)
			if ((*slots[c] = dst[c] = alloc_array(n, sizeof(float))) == NULL)
				goto oom;
		if ((r = decode_floats(in, h, a, n, dst)) != HSPH_OK)
			return r;
	}
	if (!have_points)
		return fail_at(in, in->pos, "no array in <Points>");
	d->count = (size_t)n;
	return HSPH_OK;
oom:
	hsph__message(in->error, in->error_size, "%s: out of memory for %llu particles", in->path, (unsigned long long)n);
	return HSPH_ERROR_OUT_OF_MEMORY;
}

// The whole file in memory, NUL-terminated. The size bounds every later allocation, so a stream of
// unknown length (a pipe, a device) is refused.
static hsph_result read_file(const char *path, unsigned char **out, size_t *size, char *error, size_t error_size)
{
	*out = NULL;
	FILE *f = fopen(path, "rb");
	if (f == NULL) {
		hsph__message(error, error_size, "%s: cannot open: %s", path, strerror(errno));
		return HSPH_ERROR_IO;
	}
	struct stat st;
	int stat_ok = fstat(fileno(f), &st) == 0;
	if (!stat_ok || !S_ISREG(st.st_mode)) {
		hsph__message(error, error_size, "%s: %s", path, stat_ok ? "not a regular file" : strerror(errno));
		fclose(f);
		return HSPH_ERROR_IO;
	}
	if ((uint64_t)st.st_size >= (uint64_t)SIZE_MAX) {
		hsph__message(error, error_size, "%s: too large to read", path);
		fclose(f);
		return HSPH_ERROR_LIMIT;
	}
	size_t n = (size_t)st.st_size;
	unsigned char *buf = hsph__mem_alloc(n + 1);
	if (buf == NULL) {
		hsph__message(error, error_size, "%s: out of memory for %zu bytes", path, n);
		fclose(f);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	errno = 0;
	size_t got = fread(buf, 1, n, f);
	int err = ferror(f) ? (errno ? errno : EIO) : 0;
	fclose(f);
	if (err || got != n) {
		hsph__message(error, error_size, "%s: read failed: %s", path, err ? strerror(err) : "the file shrank");
		hsph__mem_free(buf);
		return HSPH_ERROR_IO;
	}
	buf[n] = '\0';
	*out = buf;
	*size = n;
	return HSPH_OK;
}

hsph_result hsph_vtp_read_particles(const char *path, hsph_particle_dump *dump, char *error, size_t error_size)
{
	if (dump == NULL || path == NULL) {
		hsph__message(error, error_size, "hsph_vtp_read_particles: %s is NULL", path == NULL ? "path" : "dump");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(dump, 0, sizeof *dump);
	unsigned char *data;
	size_t size;
	hsph_result r = read_file(path, &data, &size, error, error_size);
	if (r != HSPH_OK)
		return r;
	header *h = hsph__mem_calloc(1, sizeof *h);
	if (h == NULL) {
		hsph__mem_free(data);
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	xml_in in = { path, error, error_size, data, size, 0 };
	r = read_header(&in, h);
	if (r == HSPH_OK)
		r = read_arrays(&in, h, dump);
	if (r == HSPH_OK && hsph__io_dump_complete(dump) != 0) {
		hsph__message(error, error_size, "%s: out of memory for %zu particles", path, dump->count);
		r = HSPH_ERROR_OUT_OF_MEMORY;
	}
	if (r != HSPH_OK)
		hsph_particle_dump_free(dump);
	hsph__mem_free(h);
	hsph__mem_free(data);
	return r;
}

// One integer array of an UnstructuredGrid's <Cells> (connectivity, offsets, types) into dst[0..n):
// exactly n values, each in [0, max].
static hsph_result decode_cell_ints(xml_in *in, const header *h, const array_ref *a, uint64_t n, uint64_t max,
                                    uint64_t *dst)
{
	if (a->type->kind == KIND_FLOAT || a->ncomp != 1)
		return fail_at(in, a->at, "cell array '%.*s': one integer component expected", (int)(a->name.n < 40 ? a->name.n : 40),
		               a->name.p);
	uint64_t bytes = 0;
	hsph_result r = block_bytes(in, h, a, &bytes);
	if (r != HSPH_OK)
		return r;
	if (bytes != n * a->type->size)
		return fail_at(in, a->at, "cell array '%.*s' holds %llu values, %llu expected", (int)(a->name.n < 40 ? a->name.n : 40),
		               a->name.p, (unsigned long long)(bytes / a->type->size), (unsigned long long)n);
	const unsigned char *p;
	if ((r = array_data(in, h, a, n, &p)) != HSPH_OK)
		return r;
	for (uint64_t i = 0; i < n; ++i, p += a->type->size) {
		double v = decode(a->type, p, h->big_endian);
		if (!(v >= 0.0 && v <= (double)max))
			return fail_at(in, (size_t)(p - in->data), "cell array '%.*s': value %g outside [0, %llu]",
			               (int)(a->name.n < 40 ? a->name.n : 40), a->name.p, v, (unsigned long long)max);
		dst[i] = (uint64_t)v;
	}
	return HSPH_OK;
}

hsph_result hsph_vtu_read_mesh(const char *path, hsph_mesh_data *mesh, double *time, char *error, size_t error_size)
{
	if (mesh == NULL || path == NULL) {
		hsph__message(error, error_size, "hsph_vtu_read_mesh: %s is NULL", path == NULL ? "path" : "mesh");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(mesh, 0, sizeof *mesh);
	if (time != NULL)
		*time = 0.0;
	unsigned char *data;
	size_t size;
	hsph_result r = read_file(path, &data, &size, error, error_size);
	if (r != HSPH_OK)
		return r;
	header *h = hsph__mem_calloc(1, sizeof *h);
	uint64_t *conn = NULL, *offsets = NULL, *types = NULL;
	float *xyz[3] = { NULL, NULL, NULL };
	xml_in in = { path, error, error_size, data, size, 0 };
	if (h == NULL) {
		r = HSPH_ERROR_OUT_OF_MEMORY;
		goto done;
	}
	if ((r = read_header(&in, h)) != HSPH_OK)
		goto done;
	if (!h->unstructured) {
		r = fail_at(&in, 0, "not an UnstructuredGrid: a tissue mesh is one (hsph_vtu_write_mesh)");
		goto done;
	}
	const uint64_t n = h->count, cells = h->cells;
	if ((conn = hsph__mem_alloc((4 * cells + 1) * sizeof *conn)) == NULL ||
	    (offsets = hsph__mem_alloc((cells + 1) * sizeof *offsets)) == NULL ||
	    (types = hsph__mem_alloc((cells + 1) * sizeof *types)) == NULL) {
		r = HSPH_ERROR_OUT_OF_MEMORY;
		goto done;
	}
	int have_points = 0, have_conn = 0, have_offsets = 0, have_types = 0;
	for (int k = 0; k < h->narrays && r == HSPH_OK; ++k) {
		const array_ref *a = &h->arrays[k];
		if (a->sec == SEC_POINTS) {
			if (have_points++ || a->type->kind != KIND_FLOAT || a->ncomp != 3) {
				r = fail_at(&in, a->at, "<Points>: one array of 3 float components expected");
				break;
			}
			for (int c = 0; c < 3; ++c)
				if ((xyz[c] = hsph__mem_alloc((n + 1) * sizeof(float))) == NULL)
					r = HSPH_ERROR_OUT_OF_MEMORY;
			if (r == HSPH_OK)
				r = decode_floats(&in, h, a, n, xyz);
		} else if (a->sec == SEC_FIELD && slice_is(a->name, "TimeValue")) {
			const unsigned char *p;
			uint64_t bytes = 0;
			if ((r = block_bytes(&in, h, a, &bytes)) == HSPH_OK && (bytes < a->type->size || a->type->kind != KIND_FLOAT))
				r = fail_at(&in, a->at, "array 'TimeValue' must hold a Float32 or Float64 value");
			if (r == HSPH_OK && (r = array_data(&in, h, a, bytes / (a->type->size * a->ncomp), &p)) == HSPH_OK &&
			    time != NULL)
				*time = decode(a->type, p, h->big_endian);
		} else if (a->sec == SEC_CELLS && slice_is(a->name, "connectivity")) {
			have_conn = 1;
			r = decode_cell_ints(&in, h, a, 4 * cells, n > 0 ? n - 1 : 0, conn);
		} else if (a->sec == SEC_CELLS && slice_is(a->name, "offsets")) {
			have_offsets = 1;
			r = decode_cell_ints(&in, h, a, cells, 4 * cells, offsets);
		} else if (a->sec == SEC_CELLS && slice_is(a->name, "types")) {
			have_types = 1;
			r = decode_cell_ints(&in, h, a, cells, 255, types);
		} else {
			r = check_block(&in, h, a); // point and cell data: not part of the mesh, but a cut file still fails
		}
	}
	if (r != HSPH_OK)
		goto done;
	if (!have_points || !have_conn || !have_offsets || !have_types) {
		r = fail_at(&in, in.pos, "missing %s", !have_points ? "<Points>" : !have_conn ? "cell array 'connectivity'"
		                                    : !have_offsets ? "cell array 'offsets'" : "cell array 'types'");
		goto done;
	}
	// Tetrahedra only (VTK_TETRA = 10), four nodes each: the offsets are 4, 8, ...
	for (uint64_t c = 0; c < cells; ++c)
		if (types[c] != 10 || offsets[c] != 4 * (c + 1)) {
			r = fail_at(&in, 0, "cell %llu: type %llu with %llu nodes: only tetrahedra (type 10, 4 nodes) are a tissue "
			            "mesh", (unsigned long long)c, (unsigned long long)types[c],
			            (unsigned long long)(offsets[c] - (c > 0 ? offsets[c - 1] : 0)));
			goto done;
		}
	mesh->nodes = hsph__mem_alloc((3 * n + 1) * sizeof *mesh->nodes);
	mesh->tets = hsph__mem_alloc((4 * cells + 1) * sizeof *mesh->tets);
	if (mesh->nodes == NULL || mesh->tets == NULL) {
		r = HSPH_ERROR_OUT_OF_MEMORY;
		goto done;
	}
	for (uint64_t i = 0; i < n; ++i)
		for (int c = 0; c < 3; ++c)
			mesh->nodes[3 * i + (uint64_t)c] = xyz[c][i];
	for (uint64_t i = 0; i < 4 * cells; ++i)
		mesh->tets[i] = (uint32_t)conn[i];
	mesh->node_count = (size_t)n;
	mesh->tet_count = (size_t)cells;
done:
	if (r == HSPH_ERROR_OUT_OF_MEMORY)
		hsph__message(error, error_size, "%s: out of memory", path);
	if (r != HSPH_OK)
		hsph_mesh_data_free(mesh);
	for (int c = 0; c < 3; ++c)
		hsph__mem_free(xyz[c]);
	hsph__mem_free(conn);
	hsph__mem_free(offsets);
	hsph__mem_free(types);
	hsph__mem_free(h);
	hsph__mem_free(data);
	return r;
}

hsph_result hsph_read_particles(const char *path, hsph_particle_dump *dump, char *error, size_t error_size)
{
	if (dump == NULL || path == NULL) {
		hsph__message(error, error_size, "hsph_read_particles: %s is NULL", path == NULL ? "path" : "dump");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(dump, 0, sizeof *dump);
	FILE *f = fopen(path, "rb");
	if (f == NULL) {
		hsph__message(error, error_size, "%s: cannot open: %s", path, strerror(errno));
		return HSPH_ERROR_IO;
	}
	// Legacy files start with "# vtk"; anything else (an XML declaration, a comment, <VTKFile>, a
	// byte-order mark) goes to the XML reader, whose message then says what the file is not.
	char head[5] = { 0 };
	size_t got = fread(head, 1, sizeof head, f);
	fclose(f);
	if (got == sizeof head && memcmp(head, "# vtk", 5) == 0)
		return hsph_vtk_read_particles(path, dump, error, error_size);
	return hsph_vtp_read_particles(path, dump, error, error_size);
}
