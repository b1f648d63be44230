/*
 * replay_main.c - runs a libFuzzer harness over files and directories without libFuzzer, so `make test` can
 * replay the committed corpus with any compiler (built with ASan + UBSan by mk/quality.mk).
 *
 *     replay NAME PATH...     each PATH is a file or a directory of files (sorted by name, not recursive)
 *
 * Every input goes through LLVMFuzzerTestOneInput(); a violated property aborts (non-zero exit), a sanitizer
 * finding aborts too (-fno-sanitize-recover). Prints one closing line: "fuzz-replay NAME: N inputs, OK".
 */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int run_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "fuzz-replay: cannot open %s\n", path);
        return -1;
    }
    if (fseek(f, 0, SEEK_END) != 0) {
        fclose(f);
        return -1;
    }
    const long len = ftell(f);
    rewind(f);
    if (len < 0) {
        fclose(f);
        return -1;
    }
    /* An exact-size heap copy, so ASan sees any read past the end of the input. */
    uint8_t *buf = malloc(len > 0 ? (size_t)len : 1U);
    if (buf == NULL) {
        fclose(f);
        return -1;
    }
    const size_t got = fread(buf, 1U, (size_t)len, f);
    fclose(f);
    if (got != (size_t)len) {
        free(buf);
        fprintf(stderr, "fuzz-replay: short read on %s\n", path);
        return -1;
    }
    (void)LLVMFuzzerTestOneInput(buf, (size_t)len);
    free(buf);
    return 0;
}

static int cmp_names(const void *a, const void *b)
{
    return strcmp(*(const char *const *)a, *(const char *const *)b);
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: %s NAME PATH...\n", argv[0]);
        return 2;
    }
    unsigned long n = 0U;
    for (int a = 2; a < argc; a++) {
        struct stat st;
        if (stat(argv[a], &st) != 0) {
            fprintf(stderr, "fuzz-replay: %s does not exist\n", argv[a]);
            return 2;
        }
        if (!S_ISDIR(st.st_mode)) {
            if (run_file(argv[a]) != 0) {
                return 2;
            }
            n++;
            continue;
        }
        DIR *d = opendir(argv[a]);
        if (d == NULL) {
            return 2;
        }
        char **names = NULL;
        size_t cnt = 0U;
        size_t cap = 0U;
        const struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            if (e->d_name[0] == '.') {
                continue;
            }
            if (cnt == cap) {
                cap = (cap == 0U) ? 64U : cap * 2U;
                char **nn = realloc(names, cap * sizeof *names);
                if (nn == NULL) {
                    return 2;
                }
                names = nn;
            }
            const size_t len = strlen(argv[a]) + strlen(e->d_name) + 2U;
            names[cnt] = malloc(len);
            if (names[cnt] == NULL) {
                return 2;
            }
            snprintf(names[cnt], len, "%s/%s", argv[a], e->d_name);
            cnt++;
        }
        closedir(d);
        if (cnt > 0U) {
            qsort(names, cnt, sizeof *names, cmp_names);
        }
        for (size_t i = 0U; i < cnt; i++) {
            if (run_file(names[i]) != 0) {
                return 2;
            }
            n++;
            free(names[i]);
        }
        free(names);
    }
    if (n == 0U) {
        fprintf(stderr, "fuzz-replay %s: no inputs found\n", argv[1]);
        return 2;
    }
    printf("fuzz-replay %s: %lu inputs, OK\n", argv[1], n);
    return 0;
}
