-- The identification table of docs/objects.md (Measured): one row per identify seed and the
-- pooled row 0-9, from the folders data/identify/sS-main, -swap, -box and -random; rates with
-- their Wilson 95 % intervals. docs/results/regenerate.sh runs it through python -m analyze sql.
WITH e AS (
    -- the identify seed and the experiment from the folder name (the table's seed column is
    -- each episode's world seed)
    SELECT regexp_extract(filename, '/s([0-9]+)-[a-z]+/episodes/', 1)::INTEGER AS seed,
           regexp_extract(filename, '/s[0-9]+-([a-z]+)/episodes/', 1) AS folder,
           object, correct, actions, flagged, flag_delay,
           object IN ('ARcube', 'ARbox', 'ARslab') AND swap_to IN ('ARcube', 'ARbox', 'ARslab')
               AS triple
    FROM identify_episodes
),
c AS (
    SELECT CASE WHEN grouping(seed) = 1 THEN '0-9' ELSE seed::VARCHAR END AS seed_label,
           grouping(seed) AS pooled, min(seed) AS first_seed,
           count(*) FILTER (folder = 'main') AS n,
           count(*) FILTER (folder = 'main' AND correct) AS ok,
           median(actions) FILTER (folder = 'main') AS med,
           count(*) FILTER (folder = 'main' AND flagged) AS fa,
           count(*) FILTER (folder = 'main' AND flagged AND correct) AS fa_ok,
           count(*) FILTER (folder = 'main' AND flagged AND NOT correct) AS fa_wrong,
           count(*) FILTER (folder = 'main' AND NOT correct) AS wrong,
           count(*) FILTER (folder = 'swap') AS sw,
           count(*) FILTER (folder = 'swap' AND flagged AND flag_delay <= 3) AS sw3,
           count(*) FILTER (folder = 'swap' AND triple) AS tr,
           count(*) FILTER (folder = 'swap' AND triple AND flagged AND flag_delay <= 3) AS tr3,
           count(*) FILTER (folder = 'box') AS bx,
           count(*) FILTER (folder = 'box' AND correct) AS bx_ok,
           count(*) FILTER (folder = 'random') AS rn,
           count(*) FILTER (folder = 'random' AND correct) AS rn_ok,
           median(actions) FILTER (folder = 'random') AS rn_med,
           -- correct of the main episodes, per hidden object
           count(*) FILTER (folder = 'main' AND object = 'ARcube' AND correct) AS cube_ok,
           count(*) FILTER (folder = 'main' AND object = 'ARcube') AS cube_n,
           count(*) FILTER (folder = 'main' AND object = 'ARcube-mirror' AND correct) AS mirror_ok,
           count(*) FILTER (folder = 'main' AND object = 'ARcube-mirror') AS mirror_n,
           count(*) FILTER (folder = 'main' AND object = 'ARcube-sparse' AND correct) AS sparse_ok,
           count(*) FILTER (folder = 'main' AND object = 'ARcube-sparse') AS sparse_n,
           count(*) FILTER (folder = 'main' AND object = 'ARbox' AND correct) AS box_ok,
           count(*) FILTER (folder = 'main' AND object = 'ARbox') AS box_n,
           count(*) FILTER (folder = 'main' AND object = 'ARslab' AND correct) AS slab_ok,
           count(*) FILTER (folder = 'main' AND object = 'ARslab') AS slab_n
    FROM e
    GROUP BY GROUPING SETS ((seed), ())
),
-- rate (k/n; Wilson 95 % interval), '' without episodes
r AS (
    SELECT *,
           list_transform(
               [[ok, n], [fa, n], [sw3, sw], [bx_ok, bx], [rn_ok, rn]],
               lambda kn: CASE WHEN kn[2] = 0 THEN '' ELSE printf(
                   '%.3f (%d/%d; %.3f-%.3f)', kn[1] / kn[2], kn[1], kn[2],
                   (kn[1] / kn[2] + 1.920729 / kn[2]
                    - 1.959964 * sqrt(kn[1] / kn[2] * (1 - kn[1] / kn[2]) / kn[2]
                                      + 0.960364 / (kn[2] * kn[2]))) / (1 + 3.841459 / kn[2]),
                   (kn[1] / kn[2] + 1.920729 / kn[2]
                    + 1.959964 * sqrt(kn[1] / kn[2] * (1 - kn[1] / kn[2]) / kn[2]
                                      + 0.960364 / (kn[2] * kn[2]))) / (1 + 3.841459 / kn[2]))
               END
           ) AS rates
    FROM c
)
SELECT seed_label AS "identify seed",
       rates[1] AS accuracy,
       med AS "median actions",
       rates[2] AS "false alarms",
       printf('%d/%d', fa_ok, ok) AS "after correct",
       printf('%d/%d', fa_wrong, wrong) AS "after wrong",
       rates[3] AS "swaps within 3",
       printf('%d/%d', tr3, tr) AS "swaps within 3 in the triple",
       rates[4] AS "box pair, ORBIT only",
       rates[5] AS "random policy",
       coalesce(rn_med::VARCHAR, '') AS "random: median actions",
       printf('%d/%d', cube_ok, cube_n) AS ARcube,
       printf('%d/%d', mirror_ok, mirror_n) AS "ARcube-mirror",
       printf('%d/%d', sparse_ok, sparse_n) AS "ARcube-sparse",
       printf('%d/%d', box_ok, box_n) AS ARbox,
       printf('%d/%d', slab_ok, slab_n) AS ARslab
FROM r
ORDER BY pooled, first_seed
