/*
 * bench_decode.c - the bare libsndfile decode that `make bench` compares
 * replay against: read every frame as float, 4096 frames at a time, and
 * print a checksum so the work cannot be optimised away.
 */
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv)
{
	SF_INFO info = { 0 };
	SNDFILE *sf;
	float *buf;
	sf_count_t n, total = 0;
	double sum = 0;

	if (argc != 2) {
		fprintf(stderr, "usage: bench_decode FILE\n");
		return 2;
	}
	sf = sf_open(argv[1], SFM_READ, &info);
	if (sf == NULL) {
		fprintf(stderr, "bench_decode: %s: %s\n", argv[1], sf_strerror(NULL));
		return 1;
	}
	buf = malloc(sizeof(float) * 4096 * (size_t)info.channels);
	while ((n = sf_readf_float(sf, buf, 4096)) > 0) {
		sum += buf[0];
		total += n;
	}
	sf_close(sf);
	free(buf);
	printf("%lld frames, checksum %g\n", (long long)total, sum);
	return 0;
}
