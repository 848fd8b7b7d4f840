/* A C program written only from the README and the header, as a new user would: creates [8,10,2,1],
   reads 320 positions and kinds, and checks that each bad input of the README gets a clear error.
   Prints "c checks: N passed, N failed". */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "epithelium.h"

static int passed = 0, failed = 0;

static void expect(int ok, const char *what) {
    if (ok) {
        passed++;
    } else {
        failed++;
        printf("FAILED: %s (last error: %s)\n", what, epi_last_error());
    }
}

/* The call failed with `status` and the message names `needle`. */
static void expect_error(epi_status got, epi_status status, const char *needle, const char *what) {
    expect(got == status && strstr(epi_last_error(), needle) != NULL, what);
}

int main(void) {
    epi_tissue *t = NULL;
    expect(epi_abi_version() == EPI_ABI_VERSION, "ABI version of the library matches the header");
    expect(epi_tissue_new_lattice(8, 10, 2, 1, NULL, NULL, 7, &t) == EPI_OK, "lattice [8,10,2,1]");
    static double xyz[960];
    static int32_t kinds[320];
    expect(epi_tissue_len(t) == 320, "320 nodes");
    expect(epi_tissue_positions(t, xyz, 960) == EPI_OK, "positions");
    expect(epi_tissue_kinds(t, kinds, 320) == EPI_OK, "kinds");
    int count[3] = {0, 0, 0};
    for (int i = 0; i < 320; i++)
        if (kinds[i] >= 0 && kinds[i] <= 2) count[kinds[i]]++;
    expect(count[EPI_STROMAL] == 80 && count[EPI_EPITHELIAL] == 80 && count[EPI_GHOST] == 160, "80/80/160");

    epi_tissue *bad = NULL;
    const double neg[3] = {-0.25, 0.0, 0.0}, inf[3] = {0.0, INFINITY, 0.0};
    expect_error(epi_tissue_new_lattice(8, 9, 2, 1, NULL, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`ny` = 9", "odd Ny");
    expect_error(epi_tissue_new_lattice(0, 10, 2, 1, NULL, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`nx` = 0", "zero Nx");
    expect_error(epi_tissue_new_lattice(8, 10, 1, 1, NULL, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`nz` = 1", "Nz < 2");
    expect_error(epi_tissue_new_lattice(8, 10, 2, 1, neg, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`perturb[0]`", "negative perturbation");
    expect_error(epi_tissue_new_lattice(8, 10, 2, 1, inf, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`perturb[1]`", "infinite perturbation");

    double pts[6] = {0.5, 0.5, 0.0, 1.5, 0.5, 0.0};
    int32_t k2[2] = {EPI_EPITHELIAL, EPI_STROMAL}, k_bad[2] = {EPI_EPITHELIAL, 3};
    expect_error(epi_tissue_new(2, pts, k2, 0.0, 2.0, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`box_x`", "zero box");
    expect_error(epi_tissue_new(2, pts, k2, 2.0, -2.0, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`box_y`", "negative box");
    expect_error(epi_tissue_new(2, pts, k_bad, 2.0, 2.0, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`kinds[1]` = 3", "unknown kind");
    pts[3] = 2.5;
    expect_error(epi_tissue_new(2, pts, k2, 2.0, 2.0, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "outside", "out of box");
    pts[3] = NAN;
    expect_error(epi_tissue_new(2, pts, k2, 2.0, 2.0, NULL, 1, &bad), EPI_ERR_INVALID_ARGUMENT, "`xyz[3]`", "NaN coordinate");
    expect_error(epi_tissue_new(2, NULL, k2, 2.0, 2.0, NULL, 1, &bad), EPI_ERR_NULL, "`xyz`", "NULL xyz");
    expect(bad == NULL, "no tissue from a failed call");

    epi_params p;
    epi_params_default(&p);
    expect_error(epi_params_set(&p, "nu", 0.0), EPI_ERR_INVALID_ARGUMENT, "`nu` = 0", "nu <= 0");
    expect_error(epi_params_set(&p, "dt", -1.0), EPI_ERR_INVALID_ARGUMENT, "`dt` = -1", "dt <= 0");
    expect_error(epi_params_set(&p, "alpha", 0.0), EPI_ERR_INVALID_ARGUMENT, "`alpha` = 0", "alpha <= 0");
    expect_error(epi_params_set(&p, "k", -20.0), EPI_ERR_INVALID_ARGUMENT, "`k` = -20", "negative stiffness");
    expect_error(epi_params_set(&p, "cutoff", -1.0), EPI_ERR_INVALID_ARGUMENT, "`cutoff` = -1", "non-positive cutoff");
    expect_error(epi_params_set(&p, "beta", NAN), EPI_ERR_INVALID_ARGUMENT, "`beta` = NaN", "NaN parameter");
    expect_error(epi_params_set(&p, "kappa", 1.0), EPI_ERR_INVALID_ARGUMENT, "`kappa`", "unknown name");
    expect(p.nu == 2.0 && p.dt == 0.001 && p.k == 20.0, "failed sets changed nothing");

    expect_error(epi_tissue_positions(t, xyz, 959), EPI_ERR_BUFFER_TOO_SMALL, "960", "short buffer");
    expect_error(epi_tissue_kinds(NULL, kinds, 320), EPI_ERR_NULL, "`t`", "NULL tissue");
    epi_tissue_free(t);
    printf("c checks: %d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
