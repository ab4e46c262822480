/*
 * fuzz_replay.c - libFuzzer harness of the replay path (`make fuzz-replay`):
 * every input is written to a file and replayed through the whole pipeline
 * as impactd --replay does (driver, ring, detector, verdicts, spectra), up
 * to the store, which it does not open. Any input must end in a run or in
 * a refusal: ASan/UBSan catch a bad read or write, libFuzzer's -timeout a
 * hang. And no truncated WAV is accepted: when the input is a WAV whose data
 * chunk declares more whole frames than follow it (read here from the
 * bytes, the way the format defines its chunks), the replay must refuse it.
 */
#include "cfg.h"
#include "log.h"
#include "run.h"

#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define CHECK(x) do { if (!(x)) abort(); } while (0)

static uint32_t le32(const uint8_t *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static uint16_t le16(const uint8_t *p)
{
	return (uint16_t)(p[0] | p[1] << 8);
}

/*
 * A RIFF WAV whose "data" chunk declares more whole frames (channels x
 * bits / 8 bytes each, from its "fmt " chunk) than the input holds after
 * it? A chunk cut inside its last, partial frame loses no frame.
 */
static int wav_cut_short(const uint8_t *d, size_t n)
{
	unsigned frame = 0;

	if (n < 12 || memcmp(d, "RIFF", 4) != 0 || memcmp(d + 8, "WAVE", 4) != 0)
		return 0;
	for (size_t off = 12; off + 8 <= n;) {
		uint32_t len = le32(d + off + 4);

		if (memcmp(d + off, "fmt ", 4) == 0 && len >= 16 && off + 24 <= n)
			frame = (unsigned)le16(d + off + 10) * (le16(d + off + 22) / 8);
		if (memcmp(d + off, "data", 4) == 0)
			return frame > 0 && (n - off - 8) / frame < len / frame;
		off += 8 + (size_t)len + (len & 1);
	}
	return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static char path[64];
	static struct cfg c;
	struct run_opts ro = { .wheel = "FUZZ" };
	struct run *r = NULL;
	int fd, rc;

	if (path[0] == '\0') {
		snprintf(path, sizeof(path), "/tmp/impactd-fuzz-replay-%d.bin", (int)getpid());
		log_set_level((enum log_level)0);	/* refusals are the rule here: not said */
	}
	fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
	CHECK(fd >= 0);
	CHECK(write(fd, data, size) == (ssize_t)size);
	close(fd);
	cfg_defaults(&c);
	c.an.block = 1024;		/* small records: more inputs a second */
	c.trig.level = 1;
	snprintf(c.acq.file, sizeof(c.acq.file), "%s", path);
	if (cfg_finish(&c) < 0)
		abort();
	rc = run_create(&r, &c, &ro);
	if (rc == 0)
		rc = run_execute(r);
	run_destroy(r);
	if (rc == 0)
		CHECK(!wav_cut_short(data, size));	/* a shorter run from a cut file */
	return 0;
}
