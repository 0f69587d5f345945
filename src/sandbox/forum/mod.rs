//! The forum: subforums, posts with comments and votes, posting, commenting, voting, deleting
//! one's own post, user pages.

mod data;
mod views;

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use axum::Router;
use axum::extract::{Path, State};
use axum::response::{Html, IntoResponse};
use axum::routing::{get, post};
use serde::Serialize;
use serde_json::json;

use super::layout::{PER_PAGE, Pager, Shell, shell};
use super::seed::{TODAY, USER_NAMES};
use super::suggest::{self, Suggestion};
use super::web::{
    self, Core, Fail, FormFields, QueryFields, Reply, SiteApp, Visitor, safe_next, see_other,
};
use crate::lock::lock;
use data::{Comment, Post, SUBFORUMS};

pub(super) const NAME: &str = "Threadline";

pub(super) fn router(seed: u64) -> Router {
    let app = Arc::new(Forum::new(seed));
    let routes = Router::new()
        .route("/", get(home))
        .route("/f/{slug}", get(subforum))
        .route("/search", get(search))
        .route(suggest::ENDPOINT, get(suggest))
        .route("/submit", get(submit_form).post(submit))
        .route("/post/{id}", get(post_page))
        .route("/post/{id}/vote", post(vote_post))
        .route("/post/{id}/comment", post(comment))
        .route("/post/{id}/delete", post(delete_post))
        .route("/comment/{id}/vote", post(vote_comment))
        .route("/u/{name}", get(user_page));
    web::finish(app, routes)
}

struct Forum {
    core: Core,
    state: Mutex<ForumState>,
    pristine: ForumState,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
enum Target {
    Post,
    Comment,
}

#[derive(Debug, Clone)]
struct ForumState {
    posts: Vec<Post>,
    comments: Vec<Comment>,
    /// Votes cast in the sandbox: (target, id, user) -> +1 or -1.
    votes: BTreeMap<(Target, u32, String), i8>,
    deleted: Vec<DeletedPost>,
    next_post: u32,
    next_comment: u32,
}

#[derive(Debug, Clone, Serialize)]
struct DeletedPost {
    id: u32,
    title: String,
    author: String,
    subforum: &'static str,
    seeded: bool,
}

impl ForumState {
    fn score(&self, target: Target, id: u32, base: i64) -> i64 {
        base + self
            .votes
            .range((target, id, String::new())..)
            .take_while(|((t, i, _), _)| *t == target && *i == id)
            .map(|(_, v)| i64::from(*v))
            .sum::<i64>()
    }

    fn my_vote(&self, target: Target, id: u32, user: Option<&str>) -> i8 {
        user.and_then(|u| self.votes.get(&(target, id, u.to_string())).copied())
            .unwrap_or(0)
    }

    fn comment_count(&self, post_id: u32) -> usize {
        self.comments
            .iter()
            .filter(|c| c.post_id == post_id)
            .count()
    }

    /// A post as the list views show it.
    fn summary<'a>(&'a self, p: &'a Post, user: Option<&str>) -> views::PostView<'a> {
        views::PostView {
            post: p,
            score: self.score(Target::Post, p.id, p.base_score),
            my_vote: self.my_vote(Target::Post, p.id, user),
            comments: self.comment_count(p.id),
        }
    }
}

impl Forum {
    fn new(seed: u64) -> Forum {
        let (posts, comments) = data::seeded(seed);
        let pristine = ForumState {
            next_post: data::FIRST_POST + posts.len() as u32,
            next_comment: data::FIRST_COMMENT + comments.len() as u32,
            posts,
            comments,
            votes: BTreeMap::new(),
            deleted: Vec::new(),
        };
        let users = std::iter::once("emma")
            .chain(USER_NAMES.iter().copied())
            .map(|u| (u.to_string(), format!("{u}123")));
        Forum {
            core: Core::new(seed ^ 0xf0f0, users),
            state: Mutex::new(pristine.clone()),
            pristine,
        }
    }

    fn render(&self, visitor: &Visitor, title: &str, body: &str) -> Html<String> {
        Html(self.page(visitor, title, body))
    }
}

impl SiteApp for Forum {
    fn core(&self) -> &Core {
        &self.core
    }

    fn page(&self, visitor: &Visitor, title: &str, body: &str) -> String {
        let header = views::header(visitor);
        shell(&Shell {
            site_name: NAME,
            title,
            header: &header,
            body,
            footer: "Threadline is a sandbox forum built into dreamscope. Everyone here is made up.",
        })
    }

    fn reset(&self) {
        *lock(&self.state) = self.pristine.clone();
    }

    fn snapshot(&self) -> serde_json::Value {
        let st = lock(&self.state);
        let created: Vec<serde_json::Value> = st
            .posts
            .iter()
            .filter(|p| !p.seeded)
            .map(|p| json!({ "id": p.id, "subforum": p.subforum, "author": p.author, "title": p.title, "body": p.body, "created": p.created, "score": st.score(Target::Post, p.id, p.base_score) }))
            .collect();
        let first_new = self.pristine.next_comment;
        let comments: Vec<&Comment> = st.comments.iter().filter(|c| c.id >= first_new).collect();
        let votes: Vec<serde_json::Value> = st
            .votes
            .iter()
            .map(|((t, id, user), v)| json!({ "target": t, "id": id, "user": user, "value": v }))
            .collect();
        json!({
            "site": "forum",
            "posts_created": created,
            "posts_deleted": st.deleted,
            "comments": comments,
            "votes": votes,
        })
    }

    fn stylesheet(&self) -> &'static str {
        concat!(
            include_str!("../assets/base.css"),
            include_str!("../assets/forum.css")
        )
    }
}

type App = State<Arc<Forum>>;

const SORTS: &[&str] = &["hot", "new", "top"];

fn sort_posts(st: &ForumState, posts: &mut [&Post], sort: &str) {
    match sort {
        "new" => posts.sort_by_key(|p| std::cmp::Reverse(p.id)),
        "top" => posts.sort_by_key(|p| {
            (
                std::cmp::Reverse(st.score(Target::Post, p.id, p.base_score)),
                std::cmp::Reverse(p.id),
            )
        }),
        _ => posts.sort_by(|a, b| {
            let hot = |p: &Post| {
                st.score(Target::Post, p.id, p.base_score) as f64
                    / f64::from(p.age_days + 2).powf(1.5)
            };
            hot(b).total_cmp(&hot(a)).then(b.id.cmp(&a.id))
        }),
    }
}

async fn home(State(app): App, visitor: Visitor) -> Html<String> {
    let body = {
        let st = lock(&app.state);
        let mut posts: Vec<&Post> = st.posts.iter().collect();
        sort_posts(&st, &mut posts, "hot");
        let top: Vec<views::PostView> = posts
            .iter()
            .take(10)
            .map(|p| st.summary(p, visitor.user.as_deref()))
            .collect();
        let counts: Vec<usize> = SUBFORUMS
            .iter()
            .map(|s| st.posts.iter().filter(|p| p.subforum == s.slug).count())
            .collect();
        views::home(&counts, &top, "/")
    };
    app.render(&visitor, "Front page", &body)
}

async fn subforum(
    State(app): App,
    visitor: Visitor,
    Path(slug): Path<String>,
    QueryFields(q): QueryFields,
) -> Reply {
    let sf = SUBFORUMS
        .iter()
        .find(|s| s.slug == slug)
        .ok_or_else(|| Fail::not_found(format!("There is no subforum “{slug}”.")))?;
    let sort = match q.get("sort") {
        None => "hot",
        Some(_) => q.choice("sort", SORTS)?,
    };
    let page = q.optional_number("page", 1, 100_000)?.unwrap_or(1) as usize;
    let body = {
        let st = lock(&app.state);
        let mut posts: Vec<&Post> = st.posts.iter().filter(|p| p.subforum == sf.slug).collect();
        sort_posts(&st, &mut posts, sort);
        let pager = Pager::new(posts.len(), page, PER_PAGE)
            .ok_or_else(|| Fail::not_found(format!("There is no page {page} in this subforum.")))?;
        let here = format!(
            "/f/{}{}",
            sf.slug,
            super::layout::query(&[
                ("sort", if sort == "hot" { "" } else { sort }),
                (
                    "page",
                    &if page > 1 {
                        page.to_string()
                    } else {
                        String::new()
                    }
                )
            ])
        );
        let views: Vec<views::PostView> = posts[pager.range()]
            .iter()
            .map(|p| st.summary(p, visitor.user.as_deref()))
            .collect();
        views::subforum(sf, &views, &pager, sort, &here)
    };
    Ok(app.render(&visitor, sf.name, &body).into_response())
}

async fn search(State(app): App, visitor: Visitor, QueryFields(q): QueryFields) -> Reply {
    let term = q.text("q", 100)?;
    let page = q.optional_number("page", 1, 100_000)?.unwrap_or(1) as usize;
    let body = {
        let st = lock(&app.state);
        let words: Vec<String> = term.split_whitespace().map(str::to_lowercase).collect();
        let mut posts: Vec<&Post> = st
            .posts
            .iter()
            .filter(|p| {
                let text = format!("{} {}", p.title, p.body).to_lowercase();
                words.iter().all(|w| text.contains(w.as_str()))
            })
            .collect();
        sort_posts(&st, &mut posts, "top");
        let pager = Pager::new(posts.len(), page, PER_PAGE)
            .ok_or_else(|| Fail::not_found(format!("There is no page {page} of these results.")))?;
        let here = format!(
            "/search{}",
            super::layout::query(&[("q", &term), ("page", &page.to_string())])
        );
        let views: Vec<views::PostView> = posts[pager.range()]
            .iter()
            .map(|p| st.summary(p, visitor.user.as_deref()))
            .collect();
        views::search(&term, &views, &pager, &here)
    };
    Ok(app
        .render(&visitor, &format!("Search: {term}"), &body)
        .into_response())
}

/// The search box's autocomplete: titles of the posts there are now, top-scored
/// first, as the search results are ranked.
async fn suggest(State(app): App, QueryFields(q): QueryFields) -> axum::Json<Vec<Suggestion>> {
    suggest::answer(&q, |typed| {
        let st = lock(&app.state);
        let mut posts: Vec<&Post> = st.posts.iter().collect();
        sort_posts(&st, &mut posts, "top");
        suggest::by_title(posts, typed, |p| &p.title, |p| format!("/post/{}", p.id))
    })
}

fn find_post<'a>(st: &'a ForumState, raw: &str) -> Result<&'a Post, Fail> {
    raw.parse::<u32>()
        .ok()
        .and_then(|id| st.posts.iter().find(|p| p.id == id))
        .ok_or_else(|| {
            Fail::not_found(format!("There is no post {raw}. It may have been deleted."))
        })
}

async fn post_page(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    QueryFields(q): QueryFields,
) -> Reply {
    let user = visitor.user.as_deref();
    let (title, body) = {
        let st = lock(&app.state);
        let p = find_post(&st, &id)?;
        let comments: Vec<views::CommentView> = st
            .comments
            .iter()
            .filter(|c| c.post_id == p.id)
            .map(|c| views::CommentView {
                comment: c,
                score: st.score(Target::Comment, c.id, c.base_score),
                my_vote: st.my_vote(Target::Comment, c.id, user),
            })
            .collect();
        let flash = if q.get("posted").is_some() {
            Some("Your post is live.")
        } else if q.get("commented").is_some() {
            Some("Your comment was added.")
        } else {
            None
        };
        (
            p.title.clone(),
            views::post(&st.summary(p, user), &comments, &visitor, flash),
        )
    };
    Ok(app.render(&visitor, &title, &body).into_response())
}

fn cast_vote(
    app: &Forum,
    visitor: &Visitor,
    target: Target,
    raw: &str,
    f: &web::Fields,
    fallback: &str,
) -> Reply {
    let next = safe_next(f.get("next").unwrap_or(fallback));
    let user = visitor.require(&next)?;
    let dir = f.choice("dir", &["up", "down"])?;
    let value: i8 = if dir == "up" { 1 } else { -1 };
    let mut st = lock(&app.state);
    let exists = raw.parse::<u32>().ok().filter(|id| match target {
        Target::Post => st.posts.iter().any(|p| p.id == *id),
        Target::Comment => st.comments.iter().any(|c| c.id == *id),
    });
    let Some(id) = exists else {
        return Err(Fail::not_found(format!(
            "There is no {} {raw} to vote on.",
            if target == Target::Post {
                "post"
            } else {
                "comment"
            }
        )));
    };
    let key = (target, id, user);
    // Voting the same way again takes the vote back, as on real forums.
    if st.votes.get(&key) == Some(&value) {
        st.votes.remove(&key);
    } else {
        st.votes.insert(key, value);
    }
    Ok(see_other(&next))
}

async fn vote_post(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    FormFields(f): FormFields,
) -> Reply {
    cast_vote(
        &app,
        &visitor,
        Target::Post,
        &id,
        &f,
        &format!("/post/{id}"),
    )
}

async fn vote_comment(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    FormFields(f): FormFields,
) -> Reply {
    let post = {
        let st = lock(&app.state);
        id.parse::<u32>()
            .ok()
            .and_then(|cid| st.comments.iter().find(|c| c.id == cid))
            .map(|c| c.post_id)
    };
    let fallback = post.map_or("/".to_string(), |p| format!("/post/{p}"));
    cast_vote(&app, &visitor, Target::Comment, &id, &f, &fallback)
}

async fn comment(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    FormFields(f): FormFields,
) -> Reply {
    let user = visitor.require(&format!("/post/{id}"))?;
    let text = f.text("body", 5000)?;
    let (post_id, cid) = {
        let mut st = lock(&app.state);
        let post_id = find_post(&st, &id)?.id;
        let cid = st.next_comment;
        st.next_comment += 1;
        st.comments.push(Comment {
            id: cid,
            post_id,
            author: user,
            body: text,
            created: TODAY.to_string(),
            base_score: 0,
            date: TODAY,
        });
        (post_id, cid)
    };
    Ok(see_other(&format!("/post/{post_id}?commented=1#c{cid}")))
}

async fn delete_post(State(app): App, visitor: Visitor, Path(id): Path<String>) -> Reply {
    let user = visitor.require(&format!("/post/{id}"))?;
    let slug = {
        let mut st = lock(&app.state);
        let p = find_post(&st, &id)?.clone();
        if p.author != user {
            return Err(Fail::forbidden("You can only delete your own posts."));
        }
        st.posts.retain(|x| x.id != p.id);
        st.deleted.push(DeletedPost {
            id: p.id,
            title: p.title,
            author: p.author,
            subforum: p.subforum,
            seeded: p.seeded,
        });
        p.subforum
    };
    Ok(see_other(&format!("/f/{slug}?sort=new")))
}

async fn submit_form(State(app): App, visitor: Visitor, QueryFields(q): QueryFields) -> Reply {
    visitor.require("/submit")?;
    let chosen = q.get("f").unwrap_or("");
    let body = views::submit_form(chosen);
    Ok(app.render(&visitor, "Create a post", &body).into_response())
}

async fn submit(State(app): App, visitor: Visitor, FormFields(f): FormFields) -> Reply {
    let user = visitor.require("/submit")?;
    let slugs: Vec<&str> = SUBFORUMS.iter().map(|s| s.slug).collect();
    let subforum = f.choice("subforum", &slugs)?;
    let title = f.text("title", 200)?;
    let body = f.optional_text("body", 20_000)?.unwrap_or_default();
    let id = {
        let mut st = lock(&app.state);
        let id = st.next_post;
        st.next_post += 1;
        st.posts.push(Post {
            id,
            subforum,
            author: user,
            title,
            body,
            created: TODAY.to_string(),
            base_score: 1,
            date: TODAY,
            age_days: 0,
            seeded: false,
        });
        id
    };
    Ok(see_other(&format!("/post/{id}?posted=1")))
}

async fn user_page(State(app): App, visitor: Visitor, Path(name): Path<String>) -> Reply {
    if !app.core.user_exists(&name) {
        return Err(Fail::not_found(format!("There is no user “{name}”.")));
    }
    let body = {
        let st = lock(&app.state);
        let user = visitor.user.as_deref();
        let mut posts: Vec<&Post> = st.posts.iter().filter(|p| p.author == name).collect();
        posts.sort_by_key(|p| std::cmp::Reverse(p.id));
        let post_views: Vec<views::PostView> = posts.iter().map(|p| st.summary(p, user)).collect();
        let comments: Vec<(&Comment, Option<&Post>)> = st
            .comments
            .iter()
            .rev()
            .filter(|c| c.author == name)
            .map(|c| (c, st.posts.iter().find(|p| p.id == c.post_id)))
            .filter(|(_, p)| p.is_some())
            .take(20)
            .collect();
        let karma: i64 = post_views.iter().map(|p| p.score).sum::<i64>()
            + st.comments
                .iter()
                .filter(|c| c.author == name)
                .map(|c| st.score(Target::Comment, c.id, c.base_score))
                .sum::<i64>();
        views::user(&name, karma, &post_views, &comments, &format!("/u/{name}"))
    };
    Ok(app.render(&visitor, &name, &body).into_response())
}
