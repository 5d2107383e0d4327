-- Identification with LIFT and PLACE (docs/objects.md, *LIFT and PLACE*): per arm, identify seeds
-- 0-4 pooled (50 episodes each) on the library learned with the lift set (data/models-lift):
-- accuracy with its Wilson 95 % interval, actions to the verdict, the LIFTs and PLACEs an
-- episode took, and per hidden object how many were named right. From the folders
-- data/identify/sS-lift (infogain, orbit,grasp,lift,place), sS-liftog (infogain, orbit,grasp)
-- and sS-liftrandom (random, orbit,grasp,lift,place); docs/results/regenerate.sh runs it
-- through python -m analyze sql.
WITH e AS (
    SELECT regexp_extract(filename, '/s[0-9]+-(lift[a-z]*)/episodes/', 1) AS arm,
           regexp_extract(filename, '/(s[0-9]+-lift[a-z]*)/episodes/', 1) AS folder,
           episode, object, correct, actions
    FROM identify_episodes
    WHERE regexp_matches(filename, '/s[0-4]-lift[a-z]*/episodes/')
),
t AS (
    SELECT regexp_extract(filename, '/(s[0-9]+-lift[a-z]*)/belief_trace/', 1) AS folder, episode,
           count(*) FILTER (action = 'LIFT') AS lifts, count(*) FILTER (action = 'PLACE') AS places
    FROM identify_trace
    WHERE phase = 'identify' AND regexp_matches(filename, '/s[0-4]-lift[a-z]*/belief_trace/')
    GROUP BY ALL
),
j AS (
    SELECT e.*, coalesce(t.lifts, 0) AS lifts, coalesce(t.places, 0) AS places
    FROM e LEFT JOIN t USING (folder, episode)
),
c AS (
    SELECT arm, count(*) AS n, count(*) FILTER (correct) AS k, count(*) FILTER (correct) / count(*) AS p,
           median(actions) AS med, avg(actions) AS mean_actions, avg(lifts) AS lifts, avg(places) AS places,
           count(*) FILTER (object = 'ARcube' AND correct) || '/' || count(*) FILTER (object = 'ARcube') AS cube,
           count(*) FILTER (object = 'ARcube-mirror' AND correct) || '/' || count(*) FILTER (object = 'ARcube-mirror') AS mirror,
           count(*) FILTER (object = 'ARcube-sparse' AND correct) || '/' || count(*) FILTER (object = 'ARcube-sparse') AS sparse,
           count(*) FILTER (object = 'ARbox' AND correct) || '/' || count(*) FILTER (object = 'ARbox') AS box,
           count(*) FILTER (object = 'ARslab' AND correct) || '/' || count(*) FILTER (object = 'ARslab') AS slab
    FROM j
    GROUP BY arm
)
SELECT CASE arm WHEN 'lift' THEN 'infogain, orbit,grasp,lift,place'
                WHEN 'liftog' THEN 'infogain, orbit,grasp'
                ELSE 'random, orbit,grasp,lift,place' END AS "policy, actions",
       printf('%.3f (%d/%d; %.3f-%.3f)', p, k, n,
              (p + 1.920729 / n - 1.959964 * sqrt(p * (1 - p) / n + 0.960364 / (n * n))) / (1 + 3.841459 / n),
              (p + 1.920729 / n + 1.959964 * sqrt(p * (1 - p) / n + 0.960364 / (n * n))) / (1 + 3.841459 / n))
           AS accuracy,
       med AS "median actions", printf('%.2f', mean_actions) AS "mean actions",
       printf('%.2f', lifts) AS "LIFTs an episode", printf('%.2f', places) AS "PLACEs an episode",
       cube AS ARcube, mirror AS "ARcube-mirror", sparse AS "ARcube-sparse", box AS ARbox, slab AS ARslab
FROM c
ORDER BY arm
