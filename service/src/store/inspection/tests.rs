//! Templates, task versions with their active one and pins, and the history, against real
//! SQLite files.

#[test]
fn only_the_newest_versions_are_kept_and_the_active_one_always() {
    let store = Store::in_memory().unwrap();
    for write in 1..=12 {
        store
            .with(|c| {
                put_task(
                    c,
                    "screw",
                    &format!("document {write}"),
                    &BTreeMap::new(),
                    5,
                    &Actor::server(),
                )
            })
            .unwrap();
    }
    let (active, versions) = store.with(|c| task(c, "screw", 0)).unwrap().unwrap();
    // The first version is active until another is activated, and is never pruned.
    assert_eq!((active.version, active.latest_version), (1, 12));
    assert_eq!(active.document, "document 1");
    assert_eq!(versions, vec![1, 8, 9, 10, 11, 12]);
    assert!(store.with(|c| task(c, "screw", 3)).unwrap().is_none());
    let (now, before) = store
        .with(|c| activate_task(c, "screw", 10, "", &Actor::server()))
        .unwrap()
        .unwrap();
    assert_eq!((now.version, now.active_version, before), (10, 10, 1));
    // Keeping one keeps the latest and the active one, whatever it is asked.
    put(&store, "screw", "document 13", 0);
    let (active, versions) = store.with(|c| task(c, "screw", 0)).unwrap().unwrap();
    assert_eq!((active.version, versions), (10, vec![10, 13]));
}

#[test]
fn activating_a_version_the_task_does_not_have_changes_nothing() {
    let store = Store::in_memory().unwrap();
    put(&store, "screw", "a", 10);
    put(&store, "screw", "b", 10);
    assert_eq!(
        store
            .with(|c| activate_task(c, "screw", 3, "", &Actor::server()))
            .unwrap(),
        None
    );
    assert_eq!(
        store
            .with(|c| activate_task(c, "housing", 1, "", &Actor::server()))
            .unwrap(),
        None
    );
    let (active, _) = store.with(|c| task(c, "screw", 0)).unwrap().unwrap();
    assert_eq!((active.version, active.latest_version), (1, 2));
}

#[test]
fn a_database_from_before_active_versions_runs_each_tasks_latest() {
    let directory = tempfile::tempdir().unwrap();
    {
        let store = Store::open(directory.path()).unwrap();
        put(&store, "screw", "a", 10);
        put(&store, "screw", "b", 10);
        put(&store, "housing", "h", 10);
        // Back to the schema before the active versions, as an older rovisd left it.
        store
            .with(|c| {
                c.execute_batch(
                    "DROP TRIGGER inspection_task_active_gone;
                     DROP TABLE inspection_task_active;
                     ALTER TABLE inspection_task DROP COLUMN template_hashes;
                     DROP TABLE audit;
                     DROP TABLE golden_image;
                     DROP TABLE archive_record;
                     DROP TABLE archive_document;
                     DROP TABLE archive_template;
                     DROP TABLE camera_mount;
                     DROP TABLE camera_head;
                     DROP TABLE scene_object;
                     DROP TABLE scene_state;",
                )?;
                let before = super::super::MIGRATIONS
                    .iter()
                    .position(|step| step.contains("CREATE TABLE inspection_task_active"))
                    .unwrap() as i64;
                c.pragma_update(None, "user_version", before)?;
                Ok(())
            })
            .unwrap();
    }
    let store = Store::open(directory.path()).unwrap();
    let active: Vec<String> = store
        .with(|c| active_tasks(c))
        .unwrap()
        .into_iter()
        .map(|task| format!("{}@{}", task.name, task.version))
        .collect();
    assert_eq!(active, ["housing@1", "screw@2"]);
}

use super::*;
use crate::store::Store;

/// Stores `document` with no template pins.
fn put(store: &Store, name: &str, document: &str, keep: u32) -> (StoredTask, bool) {
    store
        .with(|c| put_task(c, name, document, &BTreeMap::new(), keep, &Actor::server()))
        .unwrap()
}

#[test]
fn versions_stored_before_pins_are_pinned_once_to_what_they_run_with() {
    let store = Store::in_memory().unwrap();
    let pinned: BTreeMap<String, String> = [("ring".to_owned(), "abc".to_owned())].into();
    put(&store, "housing", "uses ring", 10);
    put(&store, "blank", "uses nothing", 10);
    store
        .with(|c| {
            put_task(
                c,
                "screw",
                "uses base",
                &[("base".to_owned(), "d0".to_owned())].into(),
                10,
                &Actor::server(),
            )
        })
        .unwrap();
    let pins_of = |document: &str| {
        if document.contains("ring") {
            [("ring".to_owned(), "abc".to_owned())].into()
        } else {
            BTreeMap::new()
        }
    };
    assert_eq!(
        store
            .with(|c| pin_unpinned(c, pins_of, &Actor::server()))
            .unwrap(),
        1
    );
    let pins = |name: &str| {
        store
            .with(|c| task(c, name, 0))
            .unwrap()
            .unwrap()
            .0
            .template_hashes
    };
    assert_eq!(pins("housing"), pinned);
    assert!(pins("blank").is_empty());
    // A version pinned when it was stored keeps its own pins.
    assert_eq!(pins("screw"), [("base".to_owned(), "d0".to_owned())].into());
    assert_eq!(
        store
            .with(|c| pin_unpinned(c, pins_of, &Actor::server()))
            .unwrap(),
        0
    );
}

#[test]
fn task_versions_count_up_an_unchanged_document_is_not_a_new_version_and_all_survive_reopening() {
    let directory = tempfile::tempdir().unwrap();
    {
        let store = Store::open(directory.path()).unwrap();
        let (first, changed) = put(&store, "screw", "a", 100);
        assert_eq!((first.version, changed), (1, true));
        let (same, changed) = put(&store, "screw", "a", 100);
        assert_eq!((same.version, changed), (1, false));
        let (second, _) = put(&store, "screw", "b", 100);
        assert_eq!(second.version, 2);
        put(&store, "housing", "h", 100);
    }
    let store = Store::open(directory.path()).unwrap();
    let (active, versions) = store.with(|c| task(c, "screw", 0)).unwrap().unwrap();
    assert_eq!((active.document.as_str(), versions), ("a", vec![1, 2]));
    let (old, _) = store.with(|c| task(c, "screw", 1)).unwrap().unwrap();
    assert_eq!(old.document, "a");
    assert_eq!(store.with(|c| task(c, "screw", 7)).unwrap(), None);
    let names: Vec<String> = store
        .with(|c| active_tasks(c))
        .unwrap()
        .into_iter()
        .map(|task| format!("{}@{}/{}", task.name, task.version, task.latest_version))
        .collect();
    assert_eq!(names, ["housing@1/1", "screw@1/2"]);
    assert_eq!(
        store
            .with(|c| remove_task(c, "screw", &Actor::server()))
            .unwrap()
            .unwrap()
            .version,
        2
    );
    assert_eq!(store.with(|c| task(c, "screw", 0)).unwrap(), None);
}

#[test]
fn results_keep_the_newest_per_task_page_filter_and_go_with_their_task() {
    let directory = tempfile::tempdir().unwrap();
    let store = Store::open(directory.path()).unwrap();
    put(&store, "screw", "a", 100);
    put(&store, "housing", "h", 100);
    let made = |task: &str, index: i64| StoredResult {
        id: 0,
        task: task.into(),
        passed: index % 3 != 0,
        inspected_at_ms: 1_000 + index,
        response: vec![index as u8],
        thumbnail: vec![0xff, 0xd8],
    };
    let mut ids = Vec::new();
    for index in 0..10 {
        ids.push(
            store
                .with(|c| add_result(c, &made("screw", index), 4))
                .unwrap()
                .expect("the task exists"),
        );
    }
    store
        .with(|c| add_result(c, &made("housing", 1), 4))
        .unwrap();
    let all = ResultQuery {
        limit: 100,
        failed_only: false,
        before_id: None,
    };
    let (kept, count, passed) = store.with(|c| results(c, "screw", all)).unwrap();
    // The four newest (6..=9), newest first; 6 and 9 failed.
    let order: Vec<u8> = kept.iter().map(|kept| kept.response[0]).collect();
    assert_eq!(order, [9, 8, 7, 6]);
    assert_eq!((count, passed), (4, 2));
    let (page, _, _) = store
        .with(|c| {
            results(
                c,
                "screw",
                ResultQuery {
                    limit: 2,
                    before_id: Some(ids[8]),
                    ..all
                },
            )
        })
        .unwrap();
    assert_eq!(
        page.iter().map(|kept| kept.response[0]).collect::<Vec<_>>(),
        [7, 6]
    );
    let (failed, _, _) = store
        .with(|c| {
            results(
                c,
                "screw",
                ResultQuery {
                    failed_only: true,
                    ..all
                },
            )
        })
        .unwrap();
    assert_eq!(
        failed
            .iter()
            .map(|kept| kept.response[0])
            .collect::<Vec<_>>(),
        [9, 6]
    );
    assert_eq!(
        store
            .with(|c| result(c, ids[9]))
            .unwrap()
            .unwrap()
            .inspected_at_ms,
        1_009
    );
    assert_eq!(store.with(|c| result(c, ids[0])).unwrap(), None);
    // A new version keeps the history; deleting the task takes it along.
    put(&store, "screw", "b", 100);
    assert_eq!(store.with(|c| results(c, "screw", all)).unwrap().1, 4);
    store
        .with(|c| remove_task(c, "screw", &Actor::server()))
        .unwrap();
    assert_eq!(store.with(|c| results(c, "screw", all)).unwrap().1, 0);
    assert_eq!(store.with(|c| results(c, "housing", all)).unwrap().1, 1);
}
