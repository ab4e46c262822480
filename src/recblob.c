/*
 * recblob.c - one hit's record as one lossless blob (see recblob.h).
 *
 * A channel goes in as counts when every value comes back from its count
 * through the conversion, bit for bit (the nearest count, or one either
 * side where the float multiply rounds two counts to one value); those
 * counts are one mono FLAC stream, whose frame CRCs guard the bytes (the
 * decoder does not check the MD5: libFLAC 1.4.2 always computes it).
 * Anything else is kept as float32.
 */
#include "recblob.h"
#include "log.h"

#include <FLAC/stream_decoder.h>
#include <FLAC/stream_encoder.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define KIND_FLOAT 0
#define KIND_FLAC 1
#define COUNT_MAX 8388607		/* 24-bit counts */
#define COUNT_MIN (-8388608)
#define FLAC_LEVEL 3			/* libFLAC's presets 0..8: see README Performance */
#define FLAC_BLOCK 4096

struct recblob {
	size_t nch, n;
	unsigned rate;			/* FLAC header only */
	int32_t *counts;		/* [n] */
	FLAC__StreamEncoder *enc;
	FLAC__StreamDecoder *dec;
	/* the stream in flight */
	uint8_t *out;
	size_t cap, len;
	const uint8_t *in;
	size_t in_len, in_pos, got;
	float *dst;
	const struct recblob_conv *cv;
	bool bad;
};

static void put16(uint8_t *p, unsigned v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put32(uint8_t *p, uint32_t v) { put16(p, v & 0xffff); put16(p + 2, v >> 16); }
static unsigned get16(const uint8_t *p) { return (unsigned)p[0] | (unsigned)p[1] << 8; }
static uint32_t get32(const uint8_t *p) { return get16(p) | (uint32_t)get16(p + 2) << 16; }
static void put64(uint8_t *p, uint64_t v) { put32(p, (uint32_t)v); put32(p + 4, (uint32_t)(v >> 32)); }
static uint64_t get64(const uint8_t *p) { return get32(p) | (uint64_t)get32(p + 4) << 32; }

static void putd(uint8_t *p, double x) { uint64_t u; memcpy(&u, &x, 8); put64(p, u); }
static double getd(const uint8_t *p) { uint64_t u = get64(p); double x; memcpy(&x, &u, 8); return x; }
static void putf(uint8_t *p, float x) { uint32_t u; memcpy(&u, &x, 4); put32(p, u); }
static float getf(const uint8_t *p) { uint32_t u = get32(p); float x; memcpy(&x, &u, 4); return x; }

int recblob_create(struct recblob **out, size_t nch, size_t n, double rate)
{
	struct recblob *rb;

	if (nch == 0 || nch > RECBLOB_MAX_CHANNELS || n == 0 || n > UINT32_MAX / 8)
		return -EINVAL;
	if ((rb = calloc(1, sizeof(*rb))) == NULL)
		return -ENOMEM;
	rb->nch = nch;
	rb->n = n;
	rb->rate = rate >= 1 && rate <= 655350 ? (unsigned)lround(rate) : 48000;
	if ((rb->counts = malloc(sizeof(int32_t) * n)) == NULL ||
	    (rb->enc = FLAC__stream_encoder_new()) == NULL ||
	    (rb->dec = FLAC__stream_decoder_new()) == NULL) {
		recblob_destroy(rb);
		return -ENOMEM;
	}
	*out = rb;
	return 0;
}

void recblob_destroy(struct recblob *rb)
{
	if (rb == NULL)
		return;
	if (rb->enc)
		FLAC__stream_encoder_delete(rb->enc);
	if (rb->dec)
		FLAC__stream_decoder_delete(rb->dec);
	free(rb->counts);
	free(rb);
}

size_t recblob_max_bytes(const struct recblob *rb)
{
	return RECBLOB_HEADER + rb->nch * (RECBLOB_ENTRY + 4 * rb->n);
}

/* ---- counts ------------------------------------------------------------- */

static float to_value(int32_t count, const struct recblob_conv *cv)
{
	return (float)(((double)count + cv->offset) * cv->vpc / cv->range) * cv->gain;
}

static bool same_bits(float a, float b)
{
	return memcmp(&a, &b, sizeof(a)) == 0;
}

/* The counts of x [n] into c, or false when a value is not a count's. */
static bool to_counts(const float *x, size_t n, const struct recblob_conv *cv, int32_t *c)
{
	double per = cv->vpc / cv->range * cv->gain;

	if (!cv->valid || !(per != 0) || !isfinite(per) || !(cv->range > 0))
		return false;
	for (size_t i = 0; i < n; i++) {
		double v = (double)x[i] / per - cv->offset;
		int32_t k, d;

		if (!(v > COUNT_MIN - 2.0 && v < COUNT_MAX + 2.0))
			return false;
		k = (int32_t)lrint(v);
		for (d = 0; d < 3; d++) {	/* k, then k - 1, then k + 1 */
			int32_t t = d == 0 ? k : d == 1 ? k - 1 : k + 1;

			if (t >= COUNT_MIN && t <= COUNT_MAX && same_bits(to_value(t, cv), x[i])) {
				c[i] = t;
				break;
			}
		}
		if (d == 3)
			return false;
	}
	return true;
}

/* ---- FLAC --------------------------------------------------------------- */

static FLAC__StreamEncoderWriteStatus enc_write(const FLAC__StreamEncoder *e, const FLAC__byte *buf,
						size_t bytes, uint32_t samples, uint32_t frame, void *arg)
{
	struct recblob *rb = arg;

	(void)e, (void)samples, (void)frame;
	if (bytes > rb->cap - rb->len) {
		rb->bad = true;
		return FLAC__STREAM_ENCODER_WRITE_STATUS_FATAL_ERROR;
	}
	memcpy(rb->out + rb->len, buf, bytes);
	rb->len += bytes;
	return FLAC__STREAM_ENCODER_WRITE_STATUS_OK;
}

/* The counts as a FLAC stream at out [cap]: its length, or -ENOSPC / -EIO. */
static long flac_encode(struct recblob *rb, uint8_t *out, size_t cap)
{
	FLAC__StreamEncoder *e = rb->enc;
	const FLAC__int32 *chan[1] = { rb->counts };
	FLAC__StreamEncoderInitStatus st;
	bool ok;

	rb->out = out;
	rb->cap = cap;
	rb->len = 0;
	rb->bad = false;
	if (!FLAC__stream_encoder_set_channels(e, 1) ||
	    !FLAC__stream_encoder_set_bits_per_sample(e, 24) ||
	    !FLAC__stream_encoder_set_sample_rate(e, rb->rate) ||
	    !FLAC__stream_encoder_set_compression_level(e, FLAC_LEVEL) ||
	    !FLAC__stream_encoder_set_blocksize(e, FLAC_BLOCK) ||
	    !FLAC__stream_encoder_set_total_samples_estimate(e, rb->n))
		return -EIO;
	st = FLAC__stream_encoder_init_stream(e, enc_write, NULL, NULL, NULL, rb);
	if (st != FLAC__STREAM_ENCODER_INIT_STATUS_OK) {
		log_err("libFLAC: cannot start a record's stream: %s",
			FLAC__StreamEncoderInitStatusString[st]);
		return -EIO;
	}
	ok = FLAC__stream_encoder_process(e, chan, (uint32_t)rb->n);
	ok = FLAC__stream_encoder_finish(e) && ok;
	if (rb->bad)
		return -ENOSPC;
	if (!ok) {
		log_err("libFLAC: cannot encode a record: %s",
			FLAC__StreamEncoderStateString[FLAC__stream_encoder_get_state(e)]);
		return -EIO;
	}
	return (long)rb->len;
}

static FLAC__StreamDecoderReadStatus dec_read(const FLAC__StreamDecoder *d, FLAC__byte *buf,
					      size_t *bytes, void *arg)
{
	struct recblob *rb = arg;
	size_t left = rb->in_len - rb->in_pos;

	(void)d;
	if (left == 0) {
		*bytes = 0;
		return FLAC__STREAM_DECODER_READ_STATUS_END_OF_STREAM;
	}
	if (*bytes > left)
		*bytes = left;
	memcpy(buf, rb->in + rb->in_pos, *bytes);
	rb->in_pos += *bytes;
	return FLAC__STREAM_DECODER_READ_STATUS_CONTINUE;
}

static FLAC__StreamDecoderWriteStatus dec_write(const FLAC__StreamDecoder *d, const FLAC__Frame *f,
						const FLAC__int32 *const buf[], void *arg)
{
	struct recblob *rb = arg;
	size_t m = f->header.blocksize;

	(void)d;
	if (f->header.channels != 1 || m > rb->n - rb->got) {
		rb->bad = true;
		return FLAC__STREAM_DECODER_WRITE_STATUS_ABORT;
	}
	for (size_t i = 0; i < m; i++)
		rb->dst[rb->got + i] = to_value(buf[0][i], rb->cv);
	rb->got += m;
	return FLAC__STREAM_DECODER_WRITE_STATUS_CONTINUE;
}

static void dec_error(const FLAC__StreamDecoder *d, FLAC__StreamDecoderErrorStatus st, void *arg)
{
	(void)d, (void)st;
	((struct recblob *)arg)->bad = true;
}

/* The FLAC stream in [len] into dst [n] through cv. 0 or -EPROTO. */
static int flac_decode(struct recblob *rb, const uint8_t *in, size_t len, float *dst,
		       const struct recblob_conv *cv)
{
	FLAC__StreamDecoder *d = rb->dec;
	bool ok;

	rb->in = in;
	rb->in_len = len;
	rb->in_pos = 0;
	rb->got = 0;
	rb->dst = dst;
	rb->cv = cv;
	rb->bad = false;
	if (!FLAC__stream_decoder_set_md5_checking(d, false) ||
	    FLAC__stream_decoder_init_stream(d, dec_read, NULL, NULL, NULL, NULL, dec_write, NULL,
					     dec_error, rb) != FLAC__STREAM_DECODER_INIT_STATUS_OK)
		return -EPROTO;
	ok = FLAC__stream_decoder_process_until_end_of_stream(d);
	FLAC__stream_decoder_finish(d);
	return ok && !rb->bad && rb->got == rb->n ? 0 : -EPROTO;
}

/* ---- the blob ----------------------------------------------------------- */

static void put_header(uint8_t *out, size_t nch, size_t n)
{
	memcpy(out, "IMR1", 4);
	put16(out + 4, (unsigned)nch);
	put16(out + 6, 0);
	put32(out + 8, (uint32_t)n);
}

static void put_entry(uint8_t *e, int kind, size_t bytes, const struct recblob_conv *cv)
{
	memset(e, 0, RECBLOB_ENTRY);
	e[0] = (uint8_t)kind;
	put32(e + 4, (uint32_t)bytes);
	if (kind == KIND_FLAC) {
		putd(e + 8, cv->offset);
		putd(e + 16, cv->vpc);
		putd(e + 24, cv->range);
		putf(e + 32, cv->gain);
	}
}

static size_t put_floats(uint8_t *out, const void *x, size_t n)
{
	const uint8_t *p = x;

	for (size_t i = 0; i < n; i++) {
		float v;

		memcpy(&v, p + 4 * i, 4);
		putf(out + 4 * i, v);
	}
	return 4 * n;
}

long recblob_encode(struct recblob *rb, const float *rec, const struct recblob_conv *conv,
		    uint8_t *out, size_t cap)
{
	size_t pos = RECBLOB_HEADER + rb->nch * RECBLOB_ENTRY;

	if (cap < recblob_max_bytes(rb))
		return -ENOSPC;
	put_header(out, rb->nch, rb->n);
	for (size_t ch = 0; ch < rb->nch; ch++) {
		const float *x = rec + ch * rb->n;
		uint8_t *e = out + RECBLOB_HEADER + ch * RECBLOB_ENTRY;
		long len = -1;

		if (conv && to_counts(x, rb->n, &conv[ch], rb->counts)) {
			len = flac_encode(rb, out + pos, 4 * rb->n);	/* never larger than the floats */
			if (len == -EIO)
				return len;
		}
		if (len >= 0) {
			put_entry(e, KIND_FLAC, (size_t)len, &conv[ch]);
		} else {
			len = (long)put_floats(out + pos, x, rb->n);
			put_entry(e, KIND_FLOAT, (size_t)len, NULL);
		}
		pos += (size_t)len;
	}
	return (long)pos;
}

int recblob_info(const void *blob, size_t len, struct recblob_info *info)
{
	const uint8_t *b = blob;
	size_t pos;

	if (len < RECBLOB_HEADER || memcmp(b, "IMR1", 4) != 0)
		return -EPROTO;
	info->nch = get16(b + 4);
	info->frames = get32(b + 8);
	info->counts = 0;
	if (info->nch == 0 || info->nch > RECBLOB_MAX_CHANNELS ||
	    len < RECBLOB_HEADER + info->nch * RECBLOB_ENTRY)
		return -EPROTO;
	pos = RECBLOB_HEADER + info->nch * RECBLOB_ENTRY;
	for (size_t ch = 0; ch < info->nch; ch++) {
		const uint8_t *e = b + RECBLOB_HEADER + ch * RECBLOB_ENTRY;
		size_t bytes = get32(e + 4);

		if (e[0] > KIND_FLAC || bytes > len - pos ||
		    (e[0] == KIND_FLOAT && bytes != 4 * info->frames))
			return -EPROTO;
		info->counts += e[0] == KIND_FLAC;
		pos += bytes;
	}
	return pos == len ? 0 : -EPROTO;
}

int recblob_decode(struct recblob *rb, const void *blob, size_t len, float *rec)
{
	const uint8_t *b = blob;
	struct recblob_info info;
	size_t pos;

	if (recblob_info(blob, len, &info) < 0 || info.nch != rb->nch || info.frames != rb->n)
		return -EPROTO;
	pos = RECBLOB_HEADER + rb->nch * RECBLOB_ENTRY;
	for (size_t ch = 0; ch < rb->nch; ch++) {
		const uint8_t *e = b + RECBLOB_HEADER + ch * RECBLOB_ENTRY;
		size_t bytes = get32(e + 4);
		float *x = rec + ch * rb->n;

		if (e[0] == KIND_FLOAT) {
			for (size_t i = 0; i < rb->n; i++)
				x[i] = getf(b + pos + 4 * i);
		} else {
			struct recblob_conv cv = {
				.valid = true, .offset = getd(e + 8), .vpc = getd(e + 16),
				.range = getd(e + 24), .gain = getf(e + 32),
			};

			if (flac_decode(rb, b + pos, bytes, x, &cv) < 0)
				return -EPROTO;
		}
		pos += bytes;
	}
	return 0;
}

size_t recblob_pack_floats(const void *const *ch, size_t nch, size_t n, uint8_t *out)
{
	size_t pos = RECBLOB_HEADER + nch * RECBLOB_ENTRY;

	put_header(out, nch, n);
	for (size_t c = 0; c < nch; c++) {
		put_entry(out + RECBLOB_HEADER + c * RECBLOB_ENTRY, KIND_FLOAT, 4 * n, NULL);
		pos += put_floats(out + pos, ch[c], n);
	}
	return pos;
}
