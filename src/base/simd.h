// Four float lanes for the neighbour loops of the density and force passes (issue 8).
//
// The passes sum each particle's list entries in four lanes (entry k into lane k % 4) and add the
// lanes as (l0 + l1) + (l2 + l3) at the end. That order is part of the method, not of the machine:
// the SSE2 version and the portable one below do the same IEEE operations lane by lane (no fused
// multiply-add: the library is compiled as ISO C, where GCC does not contract), so every build gives
// the same bits, and so does every thread count (each particle sums its own list).
//
// Why lanes: summed in list order, each sum is one chain of dependent additions (~4 cycles per
// entry), and the compiler, which may not reorder float additions, gathers each neighbour's fields
// with scalar loads and shuffles from eight arrays. Here a neighbour's fields are read as two packed
// float4 (particle_store.pos_vol, vel_pterm) and transposed, four neighbours at a time.
#ifndef HSPH_SIMD_H
#define HSPH_SIMD_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#define SIMD_LANES 4

#if defined(__SSE2__) && !defined(HSPH_PORTABLE_SIMD)
#include <emmintrin.h>

typedef __m128 f4;

static inline f4 f4_set1(float a) { return _mm_set1_ps(a); }
static inline f4 f4_zero(void) { return _mm_setzero_ps(); }
static inline f4 f4_add(f4 a, f4 b) { return _mm_add_ps(a, b); }
static inline f4 f4_sub(f4 a, f4 b) { return _mm_sub_ps(a, b); }
static inline f4 f4_mul(f4 a, f4 b) { return _mm_mul_ps(a, b); }
static inline f4 f4_div(f4 a, f4 b) { return _mm_div_ps(a, b); }
static inline f4 f4_sqrt(f4 a) { return _mm_sqrt_ps(a); }
// a > b ? a : b, and b when either is NaN: the `a > b ? a : b` of the scalar code.
static inline f4 f4_max(f4 a, f4 b) { return _mm_max_ps(a, b); }
// All ones where a < b, zero elsewhere.
static inline f4 f4_less(f4 a, f4 b) { return _mm_cmplt_ps(a, b); }
static inline f4 f4_and(f4 a, f4 mask) { return _mm_and_ps(a, mask); }
static inline f4 f4_or(f4 a, f4 b) { return _mm_or_ps(a, b); }
// a where the mask is set, b elsewhere (bit for bit: signs of zero kept).
static inline f4 f4_select(f4 mask, f4 a, f4 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); }
static inline void f4_store(float out[4], f4 a) { _mm_storeu_ps(out, a); }
static inline f4 f4_load(const float *a) { return _mm_loadu_ps(a); }
// Bit l set where lane l of the mask is set.
static inline int f4_movemask(f4 mask) { return _mm_movemask_ps(mask); }
static inline f4 f4_gather(const float *base, const uint32_t j[4])
{
	return _mm_setr_ps(base[j[0]], base[j[1]], base[j[2]], base[j[3]]);
}
// Four packed float4 records (base + 4 j), transposed: c0 holds the first field of each, and so on.
static inline void f4_gather4(const float *base, const uint32_t j[4], f4 *c0, f4 *c1, f4 *c2, f4 *c3)
{
	f4 r0 = _mm_loadu_ps(base + 4 * (size_t)j[0]), r1 = _mm_loadu_ps(base + 4 * (size_t)j[1]);
	f4 r2 = _mm_loadu_ps(base + 4 * (size_t)j[2]), r3 = _mm_loadu_ps(base + 4 * (size_t)j[3]);
	_MM_TRANSPOSE4_PS(r0, r1, r2, r3);
	*c0 = r0;
	*c1 = r1;
	*c2 = r2;
	*c3 = r3;
}

#else

typedef struct f4 {
	float v[4];
} f4;

#define F4_MAP(expr)                                                                                                   \
	f4 r;                                                                                                          \
	for (int l = 0; l < 4; ++l)                                                                                    \
		r.v[l] = (expr);                                                                                       \
	return r

static inline f4 f4_set1(float a) { F4_MAP(a); }
static inline f4 f4_zero(void) { F4_MAP(0.0f); }
static inline f4 f4_add(f4 a, f4 b) { F4_MAP(a.v[l] + b.v[l]); }
static inline f4 f4_sub(f4 a, f4 b) { F4_MAP(a.v[l] - b.v[l]); }
static inline f4 f4_mul(f4 a, f4 b) { F4_MAP(a.v[l] * b.v[l]); }
static inline f4 f4_div(f4 a, f4 b) { F4_MAP(a.v[l] / b.v[l]); }
static inline f4 f4_sqrt(f4 a) { F4_MAP(sqrtf(a.v[l])); }
static inline f4 f4_max(f4 a, f4 b) { F4_MAP(a.v[l] > b.v[l] ? a.v[l] : b.v[l]); }
static inline uint32_t f4_bits(float a)
{
	uint32_t u;
	memcpy(&u, &a, sizeof u);
	return u;
}
static inline float f4_float(uint32_t u)
{
	float a;
	memcpy(&a, &u, sizeof a);
	return a;
}
static inline f4 f4_less(f4 a, f4 b) { F4_MAP(f4_float(a.v[l] < b.v[l] ? 0xffffffffu : 0u)); }
static inline f4 f4_and(f4 a, f4 mask) { F4_MAP(f4_float(f4_bits(a.v[l]) & f4_bits(mask.v[l]))); }
static inline f4 f4_or(f4 a, f4 b) { F4_MAP(f4_float(f4_bits(a.v[l]) | f4_bits(b.v[l]))); }
static inline f4 f4_select(f4 mask, f4 a, f4 b)
{
	F4_MAP(f4_float((f4_bits(mask.v[l]) & f4_bits(a.v[l])) | (~f4_bits(mask.v[l]) & f4_bits(b.v[l]))));
}
static inline void f4_store(float out[4], f4 a) { memcpy(out, a.v, sizeof a.v); }
static inline f4 f4_load(const float *a) { F4_MAP(a[l]); }
static inline int f4_movemask(f4 mask)
{
	int bits = 0;
	for (int l = 0; l < 4; ++l)
		bits |= (int)(f4_bits(mask.v[l]) >> 31) << l;
	return bits;
}
static inline f4 f4_gather(const float *base, const uint32_t j[4]) { F4_MAP(base[j[l]]); }
static inline void f4_gather4(const float *base, const uint32_t j[4], f4 *c0, f4 *c1, f4 *c2, f4 *c3)
{
	for (int l = 0; l < 4; ++l) {
		const float *rec = base + 4 * (size_t)j[l];
		c0->v[l] = rec[0];
		c1->v[l] = rec[1];
		c2->v[l] = rec[2];
		c3->v[l] = rec[3];
	}
}
#undef F4_MAP

#endif

// The four lanes added in the fixed order of the method.
static inline float f4_sum(f4 a)
{
	float l[4];
	f4_store(l, a);
	return (l[0] + l[1]) + (l[2] + l[3]);
}

// Indices of the list entries [k, k + 4) and a mask of the lanes that exist: the missing ones
// repeat `pad` (a valid index) and are masked out of every sum.
static inline f4 simd_entries(const uint32_t *list, uint32_t k, uint32_t count, uint32_t pad, uint32_t j[4])
{
	static const uint32_t none = 0u, all = 0xffffffffu;
	if (k + SIMD_LANES <= count) {
		memcpy(j, list + k, SIMD_LANES * sizeof *j);
#if defined(__SSE2__) && !defined(HSPH_PORTABLE_SIMD)
		return _mm_castsi128_ps(_mm_set1_epi32(-1));
#else
		f4 m;
		for (int l = 0; l < 4; ++l)
			m.v[l] = f4_float(all);
		return m;
#endif
	}
	float lane_mask[4];
	for (int l = 0; l < 4; ++l) {
		int present = k + (uint32_t)l < count;
		j[l] = present ? list[k + (uint32_t)l] : pad;
		uint32_t bits = present ? all : none;
		memcpy(&lane_mask[l], &bits, sizeof bits);
	}
#if defined(__SSE2__) && !defined(HSPH_PORTABLE_SIMD)
	return _mm_loadu_ps(lane_mask);
#else
	f4 m;
	memcpy(m.v, lane_mask, sizeof lane_mask);
	return m;
#endif
}

// Branch-free compaction of a four-lane test: the lanes set in `keep` (bits 0-3), in ascending
// order, go to out[n], out[n + 1], ...; all four slots out[n, n + 4) are written (those past the kept
// ones are scratch the next append overwrites, so out needs 3 slots of slack), and the new count is
// returned. One table lookup per four entries replaces an append per lane, whose chain through n
// (store, add, next store) had bounded the list builds and pair filters at ~1.5 cycles per entry.
static inline const uint8_t *simd_kept_lanes(unsigned keep)
{
	static const uint8_t lanes[16][5] = { // the kept lanes, then how many
		{ 0, 0, 0, 0, 0 }, { 0, 0, 0, 0, 1 }, { 1, 0, 0, 0, 1 }, { 0, 1, 0, 0, 2 },
		{ 2, 0, 0, 0, 1 }, { 0, 2, 0, 0, 2 }, { 1, 2, 0, 0, 2 }, { 0, 1, 2, 0, 3 },
		{ 3, 0, 0, 0, 1 }, { 0, 3, 0, 0, 2 }, { 1, 3, 0, 0, 2 }, { 0, 1, 3, 0, 3 },
		{ 2, 3, 0, 0, 2 }, { 0, 2, 3, 0, 3 }, { 1, 2, 3, 0, 3 }, { 0, 1, 2, 3, 4 },
	};
	return lanes[keep & 0xfu];
}

// Appends values[l] for the lanes l kept.
static inline size_t simd_append_kept(uint32_t *out, size_t n, const uint32_t values[4], unsigned keep)
{
	const uint8_t *lane = simd_kept_lanes(keep);
	out[n] = values[lane[0]];
	out[n + 1] = values[lane[1]];
	out[n + 2] = values[lane[2]];
	out[n + 3] = values[lane[3]];
	return n + lane[4];
}

// Appends first + l for the lanes l kept (four consecutive candidates).
static inline size_t simd_append_run(uint32_t *out, size_t n, uint32_t first, unsigned keep)
{
	const uint8_t *lane = simd_kept_lanes(keep);
	out[n] = first + lane[0];
	out[n + 1] = first + lane[1];
	out[n + 2] = first + lane[2];
	out[n + 3] = first + lane[3];
	return n + lane[4];
}

#endif
